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

import numpy as np

from .attitude import pose_rate_map, rate_to_omega, rate_to_omega_dot, rotation_matrix
from .jit import kernel
from .kinematics import pose_jacobian, pose_jacobian_dot
from .platform import spatial_inertia


@kernel
def nominal_model(pose: np.ndarray, dpose: np.ndarray, model):
    """(A (6,6), B (6,6), C (6,), D_g (6,)) of eq. (4) at (X, X')."""
    A, B, C, D_g, _, _ = nominal_model_and_jacobians(pose, dpose, model)
    return A, B, C, D_g


@kernel
def nominal_model_and_jacobians(pose: np.ndarray, dpose: np.ndarray, model):
    """(A, B, C, D_g, J, J'): the nominal model and the Jacobians it was built from."""
    B_pts = model.frame_points_m
    P_pts = model.platform_points_m
    mu = model.mu_m_per_rad
    R = rotation_matrix(pose[3], pose[4], pose[5])
    G = pose_rate_map(pose)
    Gd = np.zeros((6, 6))
    Gd[3:, 3:] = rate_to_omega_dot(pose[4], pose[5], dpose[4], dpose[5])
    J = pose_jacobian(B_pts, P_pts, pose)
    Jd = pose_jacobian_dot(B_pts, P_pts, pose, dpose)
    M6 = spatial_inertia(R, model)
    m0 = (model.motor_inertia_kg_m2 / mu**2)[:, None]
    d0 = (model.motor_damping_N_m_s_per_rad / mu**2)[:, None]
    GT = np.ascontiguousarray(G.T)
    JT = np.ascontiguousarray(J.T)
    M_X = GT @ M6 @ G + JT @ (m0 * J)
    B_X = GT @ M6 @ Gd + JT @ (m0 * Jd) + JT @ (d0 * J)
    omega = rate_to_omega(pose[4], pose[5]) @ dpose[3:]
    n6 = np.zeros(6)
    n6[3:] = np.cross(omega, np.ascontiguousarray(M6[3:, 3:]) @ omega)
    w_g = np.zeros(6)
    w_g[2] = -model.mass_kg * model.gravity_m_per_s2
    return -mu * M_X, -mu * B_X, -mu * (GT @ n6), -mu * (GT @ w_g), J, Jd
