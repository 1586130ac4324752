"""Consistent initial conditions: the platform at rest in static equilibrium at a given pose.

Static balance: S(X0) T0 = b6 - w_ext = [0, 0, m g, 0, 0, 0] - w_ext. The motors hold it with
tau0 = mu T0 (motor eq. 1 at rest).

* elastic wires: T0 is the bounded distribution (T_min acts as pretension; raises
  InfeasibleTensionError when no tensions within the bounds exist). Each wire is pre-stretched so
  that k s = T0 with k = EA / ell:  ell0 = L(X0) / (1 + T0 / EA), motor angles 0.
* rigid wires: rest lengths equal L(X0); T0 is the bounded distribution where one exists, else
  the paper's minimum-norm distribution, which may be negative (``negative_wires`` counts them).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wdpr.attitude import rate_to_omega
from wdpr.errors import InfeasibleTensionError
from wdpr.integrate import state_size
from wdpr.kinematics import pose_jacobian, structure_matrix, wire_lengths
from wdpr.model import PlantModel
from wdpr.tension import bounded_tensions, min_norm_tensions


@dataclass(frozen=True)
class Equilibrium:
    y0: np.ndarray  # initial state (wdpr.integrate layout)
    rest0_m: np.ndarray  # (m,) wire rest length at motor angle 0
    tau0_N_m: np.ndarray  # (m,) holding torques
    tension0_N: np.ndarray  # (m,)
    negative_wires: int


def static_equilibrium(
    model: PlantModel,
    pose: np.ndarray,
    rigid: bool,
    t_min_N: float,
    t_max_N: float,
    w_ext: np.ndarray | None = None,
) -> Equilibrium:
    pose = np.asarray(pose, dtype=np.float64)
    w_ext = np.zeros(6) if w_ext is None else np.asarray(w_ext, dtype=np.float64)
    B, P = model.frame_points_m, model.platform_points_m
    S = structure_matrix(B, P, pose)
    demand = -w_ext.copy()
    demand[2] += model.mass_kg * model.gravity_m_per_s2
    L = wire_lengths(B, P, pose)
    y0 = np.zeros(state_size(B.shape[0], rigid))
    y0[:6] = pose
    if rigid:
        T0, feasible, _ = bounded_tensions(S, demand, t_min_N, t_max_N, t_min_N)
        if not feasible:
            T0 = min_norm_tensions(S, demand)
        rest0 = L.copy()
    else:
        T0, feasible, margin = bounded_tensions(S, demand, t_min_N, t_max_N, t_min_N)
        if not feasible:
            raise InfeasibleTensionError(
                f"no static equilibrium with {t_min_N:g} N <= T <= {t_max_N:g} N at pose {pose.tolist()}",
                margin,
            )
        rest0 = L / (1.0 + T0 / model.wire_EA_N)
    return Equilibrium(y0, rest0, model.mu_m_per_rad * T0, T0, int(np.sum(T0 < 0.0)))


def set_initial_rate(y0: np.ndarray, model: PlantModel, rigid: bool, pose_rate: np.ndarray) -> None:
    """Give the platform the pose rate X' and, for elastic wires, the motors the speeds that keep
    every stretch constant (theta' = -J X' / mu). The tensions are then those of the static
    equilibrium, not the exact dynamic ones: a start on a moving trajectory, for simulation."""
    pose = y0[:6]
    y0[6:9] = pose_rate[:3]
    y0[9:12] = rate_to_omega(pose[4], pose[5]) @ pose_rate[3:]
    if not rigid:
        m = model.frame_points_m.shape[0]
        y0[12 + m : 12 + 2 * m] = (
            -(pose_jacobian(model.frame_points_m, model.platform_points_m, pose) @ pose_rate)
            / model.mu_m_per_rad
        )
