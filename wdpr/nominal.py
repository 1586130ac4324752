"""The nominal model of eq. (4)-(5): A0 X'' + B0 X' + C0 = J^T tau + D, for the controller.

Built by the same code as the plant (wdpr.dynamics_rigid gives the derivation) from a
PlantModel holding the controller's own, possibly wrong, parameters. Pose coordinates X:

    A = -mu M_X,   M_X = G^T M6 G + J^T (M0/mu^2) J
    B = -mu B_X,   B_X = G^T M6 G' + J^T (M0/mu^2) J' + J^T (D0/mu^2) J
    C = -mu G^T [0; omega x I omega]
    D = -mu G^T (w_g + w_ext),   w_g = [0, 0, -m g, 0, 0, 0]

``nominal_model`` returns (A, B, C, D_g), D_g being the gravity part of D (w_ext = 0).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from wdpr.attitude import omega_from_rates, rate_to_omega, rate_to_omega_dot, rotation_matrix
from wdpr.jit import kernel
from wdpr.kinematics import jacobians_into
from wdpr.platform import gyroscopic_moment, platform_inertia_into

if TYPE_CHECKING:
    from wdpr.model import PlantModel


@kernel
def nominal_model(
    pose: np.ndarray, dpose: np.ndarray, model: PlantModel
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(A (6,6), B (6,6), C (6,), D_g (6,)) of eq. (4) at (X, X')."""
    A, B, C, D_g, _, _ = nominal_model_and_jacobians(pose, dpose, model)
    return A, B, C, D_g


@kernel
def nominal_model_and_jacobians(
    pose: np.ndarray, dpose: np.ndarray, model: PlantModel
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(A, B, C, D_g, J, J'): the nominal model and the Jacobians it was built from.

    With G = blockdiag(I3, H) and M6 = blockdiag(m I3, I_w), I_w = R I_b R^T, the platform terms
    are G^T M6 G = blockdiag(m I3, H^T I_w H) and G^T M6 G' = blockdiag(0, H^T I_w H'); the
    drives add sum_i (M0_i/mu^2) J_i^T J_i and so on, wire by wire.
    """
    B_pts = model.frame_points_m
    m = B_pts.shape[0]
    mu = model.mu_m_per_rad
    R = rotation_matrix(pose[3], pose[4], pose[5])
    H = rate_to_omega(pose[4], pose[5])
    Hd = rate_to_omega_dot(pose[4], pose[5], dpose[4], dpose[5])
    J = np.empty((m, 6))
    Jd = np.empty((m, 6))
    jacobians_into(B_pts, model.platform_points_m, pose, dpose, R, H, Hd, J, Jd)
    M6 = np.zeros((6, 6))
    platform_inertia_into(R, model, M6)
    M_X = np.zeros((6, 6))
    B_X = np.zeros((6, 6))
    for a in range(3):
        M_X[a, a] = model.mass_kg
        for b in range(3):
            hih, hihd = 0.0, 0.0
            for k in range(3):
                for q in range(3):
                    hih += H[k, a] * M6[3 + k, 3 + q] * H[q, b]
                    hihd += H[k, a] * M6[3 + k, 3 + q] * Hd[q, b]
            M_X[3 + a, 3 + b] = hih
            B_X[3 + a, 3 + b] = hihd
    for i in range(m):
        m0 = model.motor_inertia_kg_m2[i] / mu**2
        d0 = model.motor_damping_N_m_s_per_rad[i] / mu**2
        for a in range(6):
            for b in range(6):
                M_X[a, b] += m0 * J[i, a] * J[i, b]
                B_X[a, b] += m0 * J[i, a] * Jd[i, b] + d0 * J[i, a] * J[i, b]
    omega = np.empty(3)
    omega[0], omega[1], omega[2] = omega_from_rates(H, dpose[3:])
    n = gyroscopic_moment(R, omega, model)
    C = np.zeros(6)
    for b in range(3):
        C[3 + b] = -mu * (H[0, b] * n[0] + H[1, b] * n[1] + H[2, b] * n[2])
    D_g = np.zeros(6)
    D_g[2] = mu * model.mass_kg * model.gravity_m_per_s2  # -mu G^T w_g, w_g = [0, 0, -m g, 0, 0, 0]
    return -mu * M_X, -mu * B_X, C, D_g, J, Jd
