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

import math

import numpy as np

from wdpr.attitude import (
    omega_from_rates,
    pose_rate_map,
    rate_to_omega,
    rate_to_omega_dot,
    rotation_matrix,
)
from wdpr.jit import inline_kernel, kernel


@inline_kernel
def wire_geometry(
    B: np.ndarray, P: np.ndarray, R: np.ndarray, p: np.ndarray, i: int
) -> tuple[float, float, float, float, float, float, float]:
    """Wire i with the platform at position p[:3] and rotation R, as seven floats
    (r_x, r_y, r_z, u_x, u_y, u_z, L): r_i = R P_i, l_i = B_i - p - r_i, L_i = |l_i|, u_i = l_i / L_i.

    The one place the wire vectors are computed; the hot kernels call it wire by wire (inlined).
    """
    rx = R[0, 0] * P[i, 0] + R[0, 1] * P[i, 1] + R[0, 2] * P[i, 2]
    ry = R[1, 0] * P[i, 0] + R[1, 1] * P[i, 1] + R[1, 2] * P[i, 2]
    rz = R[2, 0] * P[i, 0] + R[2, 1] * P[i, 1] + R[2, 2] * P[i, 2]
    lx = B[i, 0] - p[0] - rx
    ly = B[i, 1] - p[1] - ry
    lz = B[i, 2] - p[2] - rz
    L = math.sqrt(lx * lx + ly * ly + lz * lz)
    return rx, ry, rz, lx / L, ly / L, lz / L, L


@inline_kernel
def wire_length_rate(
    rx: float, ry: float, rz: float, ux: float, uy: float, uz: float, twist: np.ndarray
) -> float:
    """L_i' = J_tw[i] [v; omega] = -u_i . v - (r_i x u_i) . omega for one wire (``twist`` (6,)),
    from the lever arm and unit vector of :func:`wire_geometry`."""
    return -(ux * twist[0] + uy * twist[1] + uz * twist[2]) - (
        (ry * uz - rz * uy) * twist[3]
        + (rz * ux - rx * uz) * twist[4]
        + (rx * uy - ry * ux) * twist[5]
    )


@kernel
def wire_vectors(
    B: np.ndarray, P: np.ndarray, pose: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(r, u, L): lever arms (m,3), unit vectors (m,3) and lengths (m,) at ``pose``."""
    R = rotation_matrix(pose[3], pose[4], pose[5])
    m = B.shape[0]
    r = np.empty((m, 3))
    u = np.empty((m, 3))
    L = np.empty(m)
    for i in range(m):
        r[i, 0], r[i, 1], r[i, 2], u[i, 0], u[i, 1], u[i, 2], L[i] = wire_geometry(B, P, R, pose, i)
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
def pose_jacobian_dot(
    B: np.ndarray, P: np.ndarray, pose: np.ndarray, dpose: np.ndarray
) -> np.ndarray:
    """J' (m, 6) = d/dt (J_tw G) along the motion (pose, dpose)."""
    m = B.shape[0]
    J = np.empty((m, 6))
    Jd = np.empty((m, 6))
    R = rotation_matrix(pose[3], pose[4], pose[5])
    H = rate_to_omega(pose[4], pose[5])
    Hd = rate_to_omega_dot(pose[4], pose[5], dpose[4], dpose[5])
    jacobians_into(B, P, pose, dpose, R, H, Hd, J, Jd)
    return Jd


@kernel
def jacobians_into(
    B: np.ndarray,
    P: np.ndarray,
    pose: np.ndarray,
    dpose: np.ndarray,
    R: np.ndarray,
    H: np.ndarray,
    Hd: np.ndarray,
    J: np.ndarray,
    Jd: np.ndarray,
) -> None:
    """Write J = J_tw G and J' = J_tw' G + J_tw G' into ``J`` and ``Jd`` (m, 6), in one pass.

    R, H and H' are those of ``pose`` (the caller has them already). Row i of J_tw' is
    [-u_i', -(r_i' x u_i + r_i x u_i')] (module docstring); G' = blockdiag(0, H').
    """
    wx, wy, wz = omega_from_rates(H, dpose[3:])
    for i in range(B.shape[0]):
        rx, ry, rz, ux, uy, uz, L = wire_geometry(B, P, R, pose, i)
        cx, cy, cz = wy * rz - wz * ry, wz * rx - wx * rz, wx * ry - wy * rx  # r' = omega x r
        dlx, dly, dlz = -(dpose[0] + cx), -(dpose[1] + cy), -(dpose[2] + cz)
        ul = ux * dlx + uy * dly + uz * dlz
        dux, duy, duz = (dlx - ux * ul) / L, (dly - uy * ul) / L, (dlz - uz * ul) / L
        # r x u, and (r x u)' = r' x u + r x u'
        qx, qy, qz = ry * uz - rz * uy, rz * ux - rx * uz, rx * uy - ry * ux
        dqx = cy * uz - cz * uy + ry * duz - rz * duy
        dqy = cz * ux - cx * uz + rz * dux - rx * duz
        dqz = cx * uy - cy * ux + rx * duy - ry * dux
        J[i, 0], J[i, 1], J[i, 2] = -ux, -uy, -uz
        Jd[i, 0], Jd[i, 1], Jd[i, 2] = -dux, -duy, -duz
        for c in range(3):
            J[i, 3 + c] = -(qx * H[0, c] + qy * H[1, c] + qz * H[2, c])
            Jd[i, 3 + c] = -(dqx * H[0, c] + dqy * H[1, c] + dqz * H[2, c]) - (
                qx * Hd[0, c] + qy * Hd[1, c] + qz * Hd[2, c]
            )
