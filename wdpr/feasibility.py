"""Tension feasibility of a trajectory: can wires within [T_min, T_max] hold the platform on it?

At each sample t_k the wires must supply the wrench of the platform's own motion
(wdpr.platform.wrench_demand: inertia, gyroscopic moment and weight; motor inertia acts on the
motor side and does not load the wires). Sample k is feasible when the tension margin LP of
wdpr.tension is >= 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wdpr.errors import ParameterError
from wdpr.jit import kernel
from wdpr.kinematics import structure_matrix
from wdpr.model import PlantModel
from wdpr.platform import wrench_demand
from wdpr.tension import REDUNDANCY, tension_margin
from wdpr.trajectories import SineTrajectory

DEFAULT_SAMPLES_PER_PERIOD = 361


@dataclass(frozen=True)
class FeasibilityReport:
    trajectory: str
    times_s: np.ndarray
    margins_N: np.ndarray  # best achievable tension margin per sample (negative: infeasible)
    condition_numbers: np.ndarray  # cond(S) per sample
    t_min_N: float
    t_max_N: float

    @property
    def feasible_share(self) -> float:
        return float(np.mean(self.margins_N >= 0.0))

    @property
    def min_margin_N(self) -> float:
        return float(np.min(self.margins_N))

    @property
    def condition_range(self) -> tuple[float, float]:
        return float(np.min(self.condition_numbers)), float(np.max(self.condition_numbers))


@kernel
def _margins(
    model: PlantModel,
    poses: np.ndarray,
    rates: np.ndarray,
    accels: np.ndarray,
    t_min: float,
    t_max: float,
) -> tuple[np.ndarray, np.ndarray]:
    n = poses.shape[0]
    margins = np.empty(n)
    conds = np.empty(n)
    w_ext = np.zeros(6)
    for k in range(n):
        S = structure_matrix(model.frame_points_m, model.platform_points_m, poses[k])
        demand = wrench_demand(poses[k], rates[k], accels[k], w_ext, model)
        margins[k] = tension_margin(S, demand, t_min, t_max)[0]
        s = np.linalg.svd(S)[1]
        conds[k] = s[0] / s[-1]
    return margins, conds


def check_redundancy(model: PlantModel) -> None:
    m = model.frame_points_m.shape[0]
    if m - 6 != REDUNDANCY:
        raise ParameterError(
            [f"tension distribution needs {6 + REDUNDANCY} wires (redundancy 2), geometry has {m}"]
        )


def trajectory_feasibility(
    model: PlantModel,
    trajectory: SineTrajectory,
    t_min_N: float,
    t_max_N: float,
    samples: int = DEFAULT_SAMPLES_PER_PERIOD,
) -> FeasibilityReport:
    """Margins over one period of ``trajectory`` at ``samples`` evenly spaced times (end included)."""
    check_redundancy(model)
    if not (0.0 <= t_min_N < t_max_N):
        raise ParameterError(
            [f"tension bounds [{t_min_N}, {t_max_N}] N must satisfy 0 <= T_min < T_max"]
        )
    if samples < 2:
        raise ParameterError([f"samples = {samples} must be at least 2"])
    t = np.linspace(0.0, trajectory.period_s, samples)
    X, dX, ddX = trajectory.evaluate(t)
    margins, conds = _margins(
        model,
        np.ascontiguousarray(X),
        np.ascontiguousarray(dX),
        np.ascontiguousarray(ddX),
        float(t_min_N),
        float(t_max_N),
    )
    return FeasibilityReport(trajectory.name, t, margins, conds, float(t_min_N), float(t_max_N))


def fully_feasible_attitude_ranges_rad(
    model: PlantModel,
    t_min_N: float,
    t_max_N: float,
    step_rad: float = np.deg2rad(1.0),
    max_rad: float = np.deg2rad(60.0),
    samples: int = DEFAULT_SAMPLES_PER_PERIOD,
) -> list[tuple[float, float]]:
    """Intervals [lo, hi] of the attitude amplitude b of eq. (36) (translation 0.2 m) on which
    the trajectory is 100 % feasible, scanned over 0, step, ..., max_rad.

    A scan, not a bisection: eq. (36) moves attitude and position together, so feasibility is
    not monotonic in b (a tilt can help the wires hold a displaced platform).
    """
    from wdpr.trajectories import paper_6dof

    ranges: list[tuple[float, float]] = []
    start = None
    amplitudes = np.arange(0.0, max_rad + 0.5 * step_rad, step_rad)
    for b in amplitudes:
        ok = (
            trajectory_feasibility(
                model, paper_6dof(attitude_amplitude_rad=float(b)), t_min_N, t_max_N, samples
            ).feasible_share
            == 1.0
        )
        if ok and start is None:
            start = float(b)
        if not ok and start is not None:
            ranges.append((start, float(b - step_rad)))
            start = None
    if start is not None:
        ranges.append((start, float(amplitudes[-1])))
    return ranges
