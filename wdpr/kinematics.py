"""Inverse kinematics, Jacobians and the structure matrix.

For wire i with frame point B_i (world) and platform point P_i (body), at pose
X = [p; phi, theta, psi] with rotation R (see wdpr.attitude):

    r_i = R P_i                      lever arm from the centre of mass, world axes
    l_i = B_i - p - r_i              wire vector, platform -> pulley
    L_i = |l_i|,  u_i = l_i / L_i    length and unit vector (direction of the pull)

Wire-length rates follow from the twist [v; omega]:  L_i' = -u_i . (v + omega x r_i), so

    L' = J_tw [v; omega],    J_tw row i = [-u_i^T, -(r_i x u_i)^T]          (m x 6)
    L' = J X',               J = J_tw G                                      (m x 6)

and the wrench the wires apply to the platform (about its centre of mass, world axes) is

    w = S T,                 S = -J_tw^T, column i = [u_i; r_i x u_i]         (6 x m)

S is the structure matrix. J' (for wire accelerations L'' = J X'' + J' X') is analytic:
u_i' = (l_i' - u_i (u_i . l_i')) / L_i with l_i' = -(v + omega x r_i), r_i' = omega x r_i.
"""

from __future__ import annotations

import numpy as np

from .attitude import pose_rate_map, rate_to_omega, rate_to_omega_dot, rotation_matrix
from .jit import kernel


@kernel
def wire_vectors(B: np.ndarray, P: np.ndarray, pose: np.ndarray):
    """(r, u, L): lever arms (m,3), unit vectors (m,3) and lengths (m,) at ``pose``."""
    R = rotation_matrix(pose[3], pose[4], pose[5])
    m = B.shape[0]
    r = np.empty((m, 3))
    u = np.empty((m, 3))
    L = np.empty(m)
    for i in range(m):
        for a in range(3):
            r[i, a] = R[a, 0] * P[i, 0] + R[a, 1] * P[i, 1] + R[a, 2] * P[i, 2]
        l0 = B[i, 0] - pose[0] - r[i, 0]
        l1 = B[i, 1] - pose[1] - r[i, 1]
        l2 = B[i, 2] - pose[2] - r[i, 2]
        Li = np.sqrt(l0 * l0 + l1 * l1 + l2 * l2)
        L[i] = Li
        u[i, 0] = l0 / Li
        u[i, 1] = l1 / Li
        u[i, 2] = l2 / Li
    return r, u, L


@kernel
def wire_lengths(B: np.ndarray, P: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """L(X), shape (m,)."""
    return wire_vectors(B, P, pose)[2]


@kernel
def twist_jacobian(r: np.ndarray, u: np.ndarray) -> np.ndarray:
    """J_tw (m, 6): wire-length rates from the twist [v; omega]."""
    m = r.shape[0]
    Jt = np.empty((m, 6))
    for i in range(m):
        Jt[i, 0] = -u[i, 0]
        Jt[i, 1] = -u[i, 1]
        Jt[i, 2] = -u[i, 2]
        Jt[i, 3] = -(r[i, 1] * u[i, 2] - r[i, 2] * u[i, 1])
        Jt[i, 4] = -(r[i, 2] * u[i, 0] - r[i, 0] * u[i, 2])
        Jt[i, 5] = -(r[i, 0] * u[i, 1] - r[i, 1] * u[i, 0])
    return Jt


@kernel
def structure_matrix(B: np.ndarray, P: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """S (6, m) = -J_tw^T: the wrench of unit tensions, column i = [u_i; r_i x u_i]."""
    r, u, _ = wire_vectors(B, P, pose)
    return -twist_jacobian(r, u).T.copy()


@kernel
def pose_jacobian(B: np.ndarray, P: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """J (m, 6) = J_tw G: wire-length rates from pose rates, L' = J X'."""
    r, u, _ = wire_vectors(B, P, pose)
    return twist_jacobian(r, u) @ pose_rate_map(pose)


@kernel
def pose_jacobian_dot(B: np.ndarray, P: np.ndarray, pose: np.ndarray, dpose: np.ndarray) -> np.ndarray:
    """J' (m, 6) = d/dt (J_tw G) along the motion (pose, dpose)."""
    r, u, L = wire_vectors(B, P, pose)
    H = rate_to_omega(pose[4], pose[5])
    omega = H @ dpose[3:]
    Gd = np.zeros((6, 6))
    Gd[3:, 3:] = rate_to_omega_dot(pose[4], pose[5], dpose[4], dpose[5])
    m = B.shape[0]
    Jt_dot = np.empty((m, 6))
    for i in range(m):
        ri = r[i]
        ui = u[i]
        wxr = np.cross(omega, ri)
        dl = -(dpose[:3] + wxr)
        du = (dl - ui * np.dot(ui, dl)) / L[i]
        dr_x_u = np.cross(wxr, ui) + np.cross(ri, du)
        Jt_dot[i, :3] = -du
        Jt_dot[i, 3:] = -dr_x_u
    Jt = twist_jacobian(r, u)
    return Jt_dot @ pose_rate_map(pose) + Jt @ Gd
