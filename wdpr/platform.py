"""Rigid-body dynamics of the end effector (Newton-Euler about the centre of mass, world axes).

    M6 [v'; omega'] + b6 = w_wires + w_ext,
    M6 = blockdiag(m I3, R I_b R^T),   b6 = [m g e_z; omega x (R I_b R^T) omega]

with gravity g along -z, I_b the principal inertia (body axes), and w_ext = [force; moment about
the centre of mass] in world axes.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from wdpr.attitude import pose_rate_map, rate_to_omega, rate_to_omega_dot, rotation_matrix
from wdpr.jit import inline_kernel, kernel

if TYPE_CHECKING:
    from wdpr.model import PlantModel


@kernel
def spatial_inertia(R: np.ndarray, model: PlantModel) -> np.ndarray:
    """M6 (6, 6) at rotation R."""
    M6 = np.zeros((6, 6))
    platform_inertia_into(R, model, M6)
    return M6


@inline_kernel
def platform_inertia_into(R: np.ndarray, model: PlantModel, M6: np.ndarray) -> None:
    """Write M6 = blockdiag(m I3, R I_b R^T) into the diagonal blocks of ``M6`` (6, 6); the
    off-diagonal blocks are left as they are (zero in every caller)."""
    Ib = model.inertia_diag_kg_m2
    for a in range(3):
        M6[a, a] = model.mass_kg
        for b in range(3):
            M6[3 + a, 3 + b] = (
                R[a, 0] * Ib[0] * R[b, 0] + R[a, 1] * Ib[1] * R[b, 1] + R[a, 2] * Ib[2] * R[b, 2]
            )


@inline_kernel
def gyroscopic_moment(
    R: np.ndarray, omega: np.ndarray, model: PlantModel
) -> tuple[float, float, float]:
    """omega x (R I_b R^T) omega, as three floats (world axes)."""
    Ib = model.inertia_diag_kg_m2
    wb0 = R[0, 0] * omega[0] + R[1, 0] * omega[1] + R[2, 0] * omega[2]
    wb1 = R[0, 1] * omega[0] + R[1, 1] * omega[1] + R[2, 1] * omega[2]
    wb2 = R[0, 2] * omega[0] + R[1, 2] * omega[1] + R[2, 2] * omega[2]
    h0 = R[0, 0] * Ib[0] * wb0 + R[0, 1] * Ib[1] * wb1 + R[0, 2] * Ib[2] * wb2
    h1 = R[1, 0] * Ib[0] * wb0 + R[1, 1] * Ib[1] * wb1 + R[1, 2] * Ib[2] * wb2
    h2 = R[2, 0] * Ib[0] * wb0 + R[2, 1] * Ib[1] * wb1 + R[2, 2] * Ib[2] * wb2
    return (
        omega[1] * h2 - omega[2] * h1,
        omega[2] * h0 - omega[0] * h2,
        omega[0] * h1 - omega[1] * h0,
    )


@kernel
def bias_wrench(R: np.ndarray, omega: np.ndarray, model: PlantModel) -> np.ndarray:
    """b6 (6,): weight (m g along +z in this balance) and gyroscopic moment."""
    b6 = np.zeros(6)
    b6[2] = model.mass_kg * model.gravity_m_per_s2
    b6[3], b6[4], b6[5] = gyroscopic_moment(R, omega, model)
    return b6


@inline_kernel
def platform_acceleration(
    R: np.ndarray, omega: np.ndarray, wrench: np.ndarray, model: PlantModel, out: np.ndarray
) -> None:
    """Write [v'; omega'] for applied ``wrench`` (wires + external, no gravity) into ``out`` (6,).

    Solved in body axes, where the inertia is diagonal: I_b w_b' = n_b - w_b x I_b w_b.
    """
    g = model.gravity_m_per_s2
    inv_m = 1.0 / model.mass_kg
    out[0] = wrench[0] * inv_m
    out[1] = wrench[1] * inv_m
    out[2] = wrench[2] * inv_m - g
    Ib = model.inertia_diag_kg_m2
    wb0 = R[0, 0] * omega[0] + R[1, 0] * omega[1] + R[2, 0] * omega[2]
    wb1 = R[0, 1] * omega[0] + R[1, 1] * omega[1] + R[2, 1] * omega[2]
    wb2 = R[0, 2] * omega[0] + R[1, 2] * omega[1] + R[2, 2] * omega[2]
    nb0 = R[0, 0] * wrench[3] + R[1, 0] * wrench[4] + R[2, 0] * wrench[5]
    nb1 = R[0, 1] * wrench[3] + R[1, 1] * wrench[4] + R[2, 1] * wrench[5]
    nb2 = R[0, 2] * wrench[3] + R[1, 2] * wrench[4] + R[2, 2] * wrench[5]
    a0 = (nb0 - (wb1 * Ib[2] * wb2 - wb2 * Ib[1] * wb1)) / Ib[0]
    a1 = (nb1 - (wb2 * Ib[0] * wb0 - wb0 * Ib[2] * wb2)) / Ib[1]
    a2 = (nb2 - (wb0 * Ib[1] * wb1 - wb1 * Ib[0] * wb0)) / Ib[2]
    out[3] = R[0, 0] * a0 + R[0, 1] * a1 + R[0, 2] * a2
    out[4] = R[1, 0] * a0 + R[1, 1] * a1 + R[1, 2] * a2
    out[5] = R[2, 0] * a0 + R[2, 1] * a1 + R[2, 2] * a2


@kernel
def wrench_demand(
    pose: np.ndarray, dpose: np.ndarray, ddpose: np.ndarray, w_ext: np.ndarray, model: PlantModel
) -> np.ndarray:
    """The wrench the wires must apply, S T = M6 v6' + b6 - w_ext, to follow (X, X', X'')."""
    R = rotation_matrix(pose[3], pose[4], pose[5])
    omega = rate_to_omega(pose[4], pose[5]) @ dpose[3:]
    Gd = np.zeros((6, 6))
    Gd[3:, 3:] = rate_to_omega_dot(pose[4], pose[5], dpose[4], dpose[5])
    acc6 = pose_rate_map(pose) @ ddpose + Gd @ dpose
    return spatial_inertia(R, model) @ acc6 + bias_wrench(R, omega, model) - w_ext
