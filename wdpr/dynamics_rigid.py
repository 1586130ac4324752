"""Rigid, bilateral wires: the paper's assumption. Tensions are algebraic and may be negative.

State y = [p (3), attitude (3), v (3), omega (3)]; the motor angles follow from the pose.

Derivation (first principles; replaces the paper's eq. 2, whose signs are not consistent).
Rigid wires tie every motor to the pose: ell_i = L_i(X) with ell_i = ell0_i - mu theta_i, so

    theta_i  = (ell0_i - L_i) / mu,
    theta_i' = -L_i' / mu = -(J_tw nu)_i / mu,              nu = [v; omega]
    theta_i''= -(J_tw nu' + beta)_i / mu,                   beta_i = (d/dt J_tw) nu

where beta_i = (|l_i'|^2 - (u_i . l_i')^2) / L_i - u_i . (omega x (omega x r_i)) is the part of
L_i'' that does not depend on nu'. Each motor (paper eq. 1) gives its tension

    T_i = (tau_i - M0 theta_i'' - D0 theta_i') / mu
        = [tau_i + (M0/mu) ((J_tw nu')_i + beta_i) + (D0/mu) (J_tw nu)_i] / mu.           (a)

The platform balance M6 nu' + b6 = S T + w_ext with S = -J_tw^T becomes, after substituting (a),

    [M6 + J_tw^T (M0/mu^2) J_tw] nu' = -J_tw^T [tau/mu + (M0/mu^2) beta + (D0/mu^2) J_tw nu]
                                       - b6 + w_ext.                                       (b)

The motor inertia adds a positive-definite term to the platform inertia (the paper's eq. 2
subtracts it). In pose coordinates (nu = G X', nu' = G X'' + G' X', J = J_tw G, multiply (b) by
G^T) this is the paper's form A X'' + B X' + C = J^T tau + D with

    M_X = G^T M6 G + J^T (M0/mu^2) J,  B_X = G^T M6 G' + J^T (M0/mu^2) J' + J^T (D0/mu^2) J,
    A = -mu M_X,  B = -mu B_X,  C = -mu G^T [0; omega x I omega],  D = -mu G^T (w_g + w_ext),

with w_g = [0, 0, -m g, 0, 0, 0]: see wdpr.nominal.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from wdpr.attitude import omega_to_rate, rotation_into
from wdpr.jit import inline_kernel, kernel
from wdpr.kinematics import wire_geometry
from wdpr.platform import gyroscopic_moment, platform_inertia_into
from wdpr.spd_solve import spd_solve_in_place

if TYPE_CHECKING:
    from wdpr.model import PlantModel


@inline_kernel
def _wire_bias(
    rx: float, ry: float, rz: float, ux: float, uy: float, uz: float, L: float, nu: np.ndarray
) -> tuple[float, float]:
    """(beta_i, L_i') of one wire: l' = -(v + omega x r), L' = u . l',
    beta = (|l'|^2 - (u . l')^2) / L - u . (omega x (omega x r))."""
    wx, wy, wz = nu[3], nu[4], nu[5]
    cx = wy * rz - wz * ry  # omega x r
    cy = wz * rx - wx * rz
    cz = wx * ry - wy * rx
    dlx, dly, dlz = -(nu[0] + cx), -(nu[1] + cy), -(nu[2] + cz)
    ul = ux * dlx + uy * dly + uz * dlz
    ccx = wy * cz - wz * cy  # omega x (omega x r)
    ccy = wz * cx - wx * cz
    ccz = wx * cy - wy * cx
    beta = (dlx * dlx + dly * dly + dlz * dlz - ul * ul) / L - (ux * ccx + uy * ccy + uz * ccz)
    return beta, ul


@kernel
def rigid_rhs(
    y: np.ndarray,
    tau: np.ndarray,
    w_ext: np.ndarray,
    model: PlantModel,
    rest0: np.ndarray,
    dy: np.ndarray,
    T: np.ndarray,
    f: np.ndarray,
    R: np.ndarray,
) -> None:
    """Write y' (12,) into ``dy`` and the algebraic tensions (a) into ``T`` (m,).

    ``f`` (6,) and ``R`` (3, 3) are scratch buffers. (b) is assembled wire by wire and solved by
    Cholesky (its matrix is positive definite); a state that is no longer finite gives NaN.
    """
    B = model.frame_points_m
    P = model.platform_points_m
    m = B.shape[0]
    mu = model.mu_m_per_rad
    M0 = model.motor_inertia_kg_m2
    D0 = model.motor_damping_N_m_s_per_rad
    rotation_into(y[3], y[4], y[5], R)
    nu = y[6:12]
    Jt = np.empty((m, 6))
    beta = np.empty(m)
    dL = np.empty(m)
    M = np.zeros((6, 6))
    platform_inertia_into(R, model, M)
    bias = gyroscopic_moment(R, nu[3:], model)
    f[0] = w_ext[0]
    f[1] = w_ext[1]
    f[2] = w_ext[2] - model.mass_kg * model.gravity_m_per_s2
    f[3] = w_ext[3] - bias[0]
    f[4] = w_ext[4] - bias[1]
    f[5] = w_ext[5] - bias[2]
    # (b), wire by wire: M = M6 + J_tw^T (M0/mu^2) J_tw (lower triangle), f = w_ext - b6 - J_tw^T load
    for i in range(m):
        rx, ry, rz, ux, uy, uz, Li = wire_geometry(B, P, R, y, i)
        Jt[i, 0] = -ux
        Jt[i, 1] = -uy
        Jt[i, 2] = -uz
        Jt[i, 3] = -(ry * uz - rz * uy)
        Jt[i, 4] = -(rz * ux - rx * uz)
        Jt[i, 5] = -(rx * uy - ry * ux)
        beta[i], dL[i] = _wire_bias(rx, ry, rz, ux, uy, uz, Li, nu)
        m0 = M0[i] / mu**2
        load = tau[i] / mu + m0 * beta[i] + (D0[i] / mu**2) * dL[i]
        for a in range(6):
            f[a] -= Jt[i, a] * load
            for b in range(a + 1):
                M[a, b] += m0 * Jt[i, a] * Jt[i, b]
    spd_solve_in_place(M, f)  # f <- nu'
    for i in range(m):  # (a): T from L'' = J_tw nu' + beta
        ddL = beta[i]
        for a in range(6):
            ddL += Jt[i, a] * f[a]
        T[i] = (tau[i] + (M0[i] / mu) * ddL + (D0[i] / mu) * dL[i]) / mu
    dy[0:3] = nu[:3]
    omega_to_rate(y[4], y[5], y[9:12], dy[3:6])
    dy[6:12] = f
