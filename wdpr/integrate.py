"""Fixed-step RK4 over one communication window, inputs held constant (zero-order hold).

The window [t, t + dt] is split into n = ceil(dt / max_substep) equal sub-steps, so a variable
communication step keeps the sub-step at or below the one the convergence study chose.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from wdpr.dynamics_elastic import elastic_rhs
from wdpr.dynamics_rigid import rigid_rhs
from wdpr.jit import kernel

if TYPE_CHECKING:
    from wdpr.model import PlantModel

N_POSE_TWIST = 12  # p, attitude, v, omega


@kernel
def state_size(n_wires: int, rigid: bool) -> int:
    return N_POSE_TWIST if rigid else N_POSE_TWIST + 2 * n_wires


@kernel
def rhs(
    y: np.ndarray,
    tau: np.ndarray,
    w_ext: np.ndarray,
    model: PlantModel,
    rest0: np.ndarray,
    rigid: bool,
    dy: np.ndarray,
    T: np.ndarray,
    f: np.ndarray,
    R: np.ndarray,
) -> None:
    if rigid:
        rigid_rhs(y, tau, w_ext, model, rest0, dy, T, f, R)
    else:
        elastic_rhs(y, tau, w_ext, model, rest0, dy, T, f, R)


@kernel
def integrate_window(
    y: np.ndarray,
    tau: np.ndarray,
    w_ext: np.ndarray,
    model: PlantModel,
    rest0: np.ndarray,
    rigid: bool,
    dt: float,
    max_substep: float,
    T_out: np.ndarray,
) -> int:
    """Advance ``y`` in place by ``dt`` seconds; write tensions at the end into ``T_out``.

    Returns the number of sub-steps taken.
    """
    n = max(1, int(math.ceil(dt / max_substep * (1.0 - 1e-12))))
    h = dt / n
    size = y.shape[0]
    k1 = np.empty(size)
    k2 = np.empty(size)
    k3 = np.empty(size)
    k4 = np.empty(size)
    yt = np.empty(size)
    f = np.empty(6)
    R = np.empty((3, 3))
    for _ in range(n):
        rhs(y, tau, w_ext, model, rest0, rigid, k1, T_out, f, R)
        for j in range(size):
            yt[j] = y[j] + 0.5 * h * k1[j]
        rhs(yt, tau, w_ext, model, rest0, rigid, k2, T_out, f, R)
        for j in range(size):
            yt[j] = y[j] + 0.5 * h * k2[j]
        rhs(yt, tau, w_ext, model, rest0, rigid, k3, T_out, f, R)
        for j in range(size):
            yt[j] = y[j] + h * k3[j]
        rhs(yt, tau, w_ext, model, rest0, rigid, k4, T_out, f, R)
        for j in range(size):
            y[j] += h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
    rhs(y, tau, w_ext, model, rest0, rigid, k1, T_out, f, R)
    return n
