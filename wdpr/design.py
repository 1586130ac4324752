"""Design of the ``feasible`` geometry: frame points that keep the paper's trajectories
tension-feasible, found by a small optimisation.

Layout (six numbers): the platform points stay those of ``table1-corrected``; the frame points
keep Table 1's pairing of wires to frame corners, in two groups of four at the corners
(+/-a, +/-b, z) of a rectangle, wires 1-4 at (a1, b1, z1) and wires 5-8 at (a2, b2, z2).
The plan must fit the wind-tunnel frame, |x| <= 0.55 m and |y| <= 0.85 m; heights are free
within [Z_LOW_M, Z_HIGH_M].

Objective (maximised): the feasible share of eq. (36), plus a small reward for margin so the
search is not flat, minus a penalty unless the prototype 1-DOF trajectory is fully feasible.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import differential_evolution

from wdpr.feasibility import trajectory_feasibility
from wdpr.geometry import Geometry
from wdpr.model import PlantModel
from wdpr.trajectories import paper_6dof, prototype_1dof

PLAN_HALF_X_M = 0.55
PLAN_HALF_Y_M = 0.85
Z_LOW_M = -1.6
Z_HIGH_M = 0.4
CORNER_SIGNS = np.array(
    [[1, 1], [1, -1], [-1, -1], [-1, 1], [-1, 1], [1, 1], [1, -1], [-1, -1]], dtype=float
)
MARGIN_REWARD_SCALE_N = 50.0


@dataclass(frozen=True)
class DesignResult:
    parameters: np.ndarray  # (a1, b1, z1, a2, b2, z2) in m
    frame_points_m: np.ndarray  # (8, 3)
    share_6dof: float
    share_1dof: float
    evaluations: int


def frame_points_from(params: np.ndarray) -> np.ndarray:
    a1, b1, z1, a2, b2, z2 = params
    points = np.empty((8, 3))
    points[:4, 0:2] = CORNER_SIGNS[:4] * [a1, b1]
    points[:4, 2] = z1
    points[4:, 0:2] = CORNER_SIGNS[4:] * [a2, b2]
    points[4:, 2] = z2
    return points


def _score(params: np.ndarray, base: PlantModel, t_min: float, t_max: float, samples: int) -> float:
    model = base._replace(frame_points_m=frame_points_from(params))
    six = trajectory_feasibility(model, paper_6dof(), t_min, t_max, samples)
    one = trajectory_feasibility(model, prototype_1dof(), t_min, t_max, samples)
    reward = (
        np.mean(np.clip(six.margins_N, -MARGIN_REWARD_SCALE_N, MARGIN_REWARD_SCALE_N))
        / MARGIN_REWARD_SCALE_N
    )
    penalty = 0.0 if one.min_margin_N >= 0.0 else 1.0 - one.min_margin_N / MARGIN_REWARD_SCALE_N
    return -(six.feasible_share + 0.05 * reward - penalty)


def design_feasible_frame(
    base: PlantModel,
    platform_from: Geometry,
    t_min_N: float,
    t_max_N: float,
    samples: int = 73,
    seed: int = 1,
    maxiter: int = 40,
) -> DesignResult:
    """Optimise the six layout numbers; ``base`` supplies mass and inertia."""
    base = base._replace(platform_points_m=np.ascontiguousarray(platform_from.platform_points_m))
    bounds = [(0.05, PLAN_HALF_X_M), (0.05, PLAN_HALF_Y_M), (Z_LOW_M, Z_HIGH_M)] * 2
    result = differential_evolution(
        _score,
        bounds,
        args=(base, t_min_N, t_max_N, samples),
        seed=seed,
        maxiter=maxiter,
        popsize=12,
        tol=1e-6,
        polish=False,
    )
    points = frame_points_from(result.x)
    model = base._replace(frame_points_m=points)
    six = trajectory_feasibility(model, paper_6dof(), t_min_N, t_max_N)
    one = trajectory_feasibility(model, prototype_1dof(), t_min_N, t_max_N)
    return DesignResult(result.x, points, six.feasible_share, one.feasible_share, int(result.nfev))
