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

import numpy as np

from .attitude import omega_to_rate, rotation_matrix
from .jit import kernel
from .kinematics import twist_jacobian
from .platform import bias_wrench, spatial_inertia


@kernel
def wire_acceleration_bias(r, u, L, nu) -> np.ndarray:
    """beta (m,): the part of L'' that does not depend on the twist rate nu'."""
    m = r.shape[0]
    beta = np.empty(m)
    v = nu[:3]
    w = nu[3:]
    for i in range(m):
        dl = -(v + np.cross(w, r[i]))
        ul = np.dot(u[i], dl)
        beta[i] = (np.dot(dl, dl) - ul * ul) / L[i] - np.dot(u[i], np.cross(w, np.cross(w, r[i])))
    return beta


@kernel
def rigid_rhs(y, tau, w_ext, model, rest0, dy, T, f, R) -> None:
    """Write y' (12,) into ``dy`` and the algebraic tensions (a) into ``T`` (m,); f, R unused."""
    B = model.frame_points_m
    P = model.platform_points_m
    m = B.shape[0]
    mu = model.mu_m_per_rad
    M0 = model.motor_inertia_kg_m2
    D0 = model.motor_damping_N_m_s_per_rad
    R = rotation_matrix(y[3], y[4], y[5])
    r = (R @ P.T).T.copy()
    u = np.empty((m, 3))
    L = np.empty(m)
    for i in range(m):
        l = B[i] - y[:3] - r[i]
        L[i] = np.sqrt(np.dot(l, l))
        u[i] = l / L[i]
    nu = y[6:12]
    Jt = twist_jacobian(r, u)
    beta = wire_acceleration_bias(r, u, L, nu)
    dL = Jt @ nu
    M_eff = spatial_inertia(R, model) + Jt.T @ ((M0 / mu**2)[:, None] * Jt)
    load = tau / mu + (M0 / mu**2) * beta + (D0 / mu**2) * dL
    rhs = -(Jt.T @ load) - bias_wrench(R, y[9:12], model) + w_ext
    dnu = np.linalg.solve(M_eff, rhs)
    ddL = Jt @ dnu + beta
    for i in range(m):
        T[i] = (tau[i] + (M0[i] / mu) * ddL[i] + (D0[i] / mu) * dL[i]) / mu
    dy[0:3] = nu[:3]
    omega_to_rate(y[4], y[5], y[9:12], dy[3:6])
    dy[6:12] = dnu
