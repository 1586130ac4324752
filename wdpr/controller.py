"""The RBF-network adaptive PD controller of the paper (eq. 11-15, 26-27), with its baselines.

With e = X - Xd (eq. 10), x = [e; e'] and the nominal model of eq. (5) (wdpr.nominal),

    u   = A0 (Xd'' - Kd e' - Kp e) + B0 X' + C0 - D_g0 - z_hat          (eq. 15)
    tau = (J^T)^+ u                                                     (pseudo_inverse)

D_g0 is the nominal weight: we compensate it (the paper leaves it to the network; set
``compensate_gravity`` false for that). Against A X'' + B X' + C = J^T tau + D the error obeys
e'' + Kd e' + Kp e = A0^-1 (zeta - z_hat) (eq. 16), i.e. x' = K1 x + K2 (zeta - z_hat) with
K1 = [[0, I], [-Kp, -Kd]] and K2 = [0; A0^-1].

RBF network (eq. 11). Theta_j = exp(-|x - c_j|^2 / (2 b_j^2)), 5 nodes. The network's output is
an acceleration correction a_hat = Xi^T Theta(x), and the compensation of eq. (15) is
z_hat = A0 a_hat: the error equation becomes e'' + Kd e' + Kp e = eta - a_hat with
eta = A0^-1 zeta, i.e. x' = K1 x + K2 (eta - a_hat) with K2 = [0; I].
Why not z_hat = Xi^T Theta directly (eq. 11 as printed): in the units of eq. (4) A0^-1 is about
3000 on the attitude axes and 10 on translation, so any adaptation gain is either unstable on the
attitude axes in discrete time (the textbook gamma = 20 gives a rate near 1e6 1/s) or leaves
translation unlearnt for hours, and a matrix gain that equalises them at one pose is so badly
conditioned (1e12) that a few centimetres of motion wreck it. In acceleration units the axes
differ only through Kp, which a constant diagonal gain absorbs.

Adaptive law. With P from P K1 + K1^T P = -Q (Q: see lyapunov_weights), a constant diagonal gain G > 0 and
V = x^T P x + tr(Xi~ G^-1 Xi~^T), Xi~ = Xi* - Xi_hat, the choice

    Xi_hat' = Theta(x) x^T P K2 G  [ - sigma |x|_n Xi_hat  (e-modification, optional) ]

gives V' = -x^T Q x + 2 x^T P K2 eps (eps: approximation error), so V decreases outside a ball
set by |eps|. The e-modification leaks the weights towards zero at sigma |x|_n (1/s), with
|x|_n the error norm in units of the RBF centre spacings; it is kept outside G, whose entries
(1e2..1e7) would make the leakage stiff in discrete time. It bounds the weights when the error
is not persistently exciting (the drift seen when nothing is left to learn). This is eq. (27)
with the sign that our e = X - Xd requires (the paper's minus sign belongs to e = Xd - X).
G_k = gamma Kp_k / (|Theta(0)|^2 P[k, 6+k]) makes ``gamma`` (1/s) the rate at which a_hat_k
approaches a constant eta_k quasi-statically, on every axis.
Discrete: one sample per communication step, z_hat from the present weights (zero-order hold),
then the weights advance by explicit Euler over the step (stable while gamma * h << 1).

Tension handling. ``bounded`` keeps the wrench J^T tau = u and moves tau in the null space of
J^T so that the tensions it implies, T = (tau + (M0/mu) L'' + (D0/mu) L') / mu with
L'' = J a + J' X' for the commanded acceleration a, lie in [T_min, T_max] (wdpr.tension).
Torques are then clipped to +/- the torque limit; clipping is reported.

Motor-speed damping (optional, default off = the paper). The law above assumes rigid wires. With
elastic wires it commands torques on heavy drives (M0 / mu^2 = 77 kg per wire here) through
springs while seeing only the light platform: non-collocated, and unstable at any gain scale
(scripts/controller_stability.py). A collocated term tau -= Kv (theta' - theta'_ref), with
theta'_ref = -J X'_d / mu the motor speeds of the desired motion, damps the drives; it needs the
measured motor speeds and Kv h / M0 < 2 for the sampled loop.

RBF inputs. ``raw`` (the paper's form): Theta of x itself, node j centred at grid_j * (pose
scale on the errors, rate scale on the rates), widths in the inputs' units. Errors beyond the
centres' range (a few pose scales) leave every node flat, and z_hat collapses to zero with them.
``normalised``: Theta of x_n = tanh(x / scale), every input of order 1 and bounded, node j at
grid_j on every input, widths in those units (the textbook's 3 by default). Every node then
answers at any error: with width 3 the centre node is at least exp(-12 / 18) = 0.51 for any
input (|x_n - 0|^2 <= 12), and |Theta(x_n)|^2 stays within [0.26, 1] |Theta(0)|^2 (the low end
at inputs of mixed signs), so the network's output can follow the uncertainty wherever the
errors go.

The uncertainty of the step that just ended (zeta, eq. 7) is measured in every mode and is an
output (wdpr.uncertainty). Modes: ``rbf_pd`` (the paper), ``rbf_pd_composite`` (the paper's law
plus the prediction term of composite adaptation, wdpr.uncertainty, rate ``gamma_composite``),
``pd`` (z_hat = 0, no learning), ``computed_torque`` (z_hat = 0; meant to run with the plant's
true parameters as its nominal ones, which the scenario supplies).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from scipy.linalg import solve_continuous_lyapunov

from wdpr.jit import kernel
from wdpr.kinematics import structure_matrix
from wdpr.nominal import nominal_model_and_jacobians
from wdpr.spd_solve import spd_solve_in_place
from wdpr.tension import bounded_tensions
from wdpr.uncertainty import (
    composite_update,
    measured_uncertainty,
    nominal_acceleration,
    remember_step,
)

if TYPE_CHECKING:
    from wdpr.model import PlantModel

N_INPUTS = 12
NODE_GRID = np.array([-1.0, -0.5, 0.0, 0.5, 1.0])  # centre of node j = grid_j * scale of each input


class ControllerGains(NamedTuple):
    kp: np.ndarray  # (6,)
    kd: np.ndarray  # (6,)
    P: np.ndarray  # (12, 12) Lyapunov matrix
    centres: np.ndarray  # (12, 5)
    widths: np.ndarray  # (5,)
    G: np.ndarray  # (6, 6) adaptation gain, diagonal positive
    sigma: float  # e-modification rate, 1/s (0: off)
    x_scale: np.ndarray  # (12,) RBF centre spacing per input, to normalise |x|
    torque_limit_N_m: float
    learn: bool  # rbf_pd
    bounded: bool
    t_min_N: float
    t_max_N: float
    compensate_gravity: bool
    motor_damping_N_m_s_per_rad: float  # Kv of the collocated damping (0: off, the paper)
    normalised: bool  # RBF inputs tanh(x / x_scale) (else x itself)
    composite: bool  # rbf_pd_composite
    composite_gain: float  # g_c = gamma_c / |Theta(0)|^2 (wdpr.uncertainty)
    filter_rate_per_s: float  # lambda of the prediction term's filter


def lyapunov_weights(kp: np.ndarray, q: float, rate_weight: float) -> np.ndarray:
    """Q = diag(q on the errors, rate_weight q / Kp_k on their rates).

    Per axis the adaptation drives s = p12 e + p22 e' to zero, after which e decays at
    p12 / p22 = Kd q1 / (q1 + Kp q2). With Q = q I that is Kd / (1 + Kp): 0.05 1/s for the x axis
    of eq. (33), so a learnt bias would take a minute to fade. q2 = q1 / Kp makes it Kd / 2.
    """
    return np.diag(np.r_[np.full(6, q), rate_weight * q / np.asarray(kp, dtype=float)])


def lyapunov_matrix(
    kp: np.ndarray, kd: np.ndarray, q: float, rate_weight: float = 1.0
) -> np.ndarray:
    """P solving P K1 + K1^T P = -Q (scipy), Q from :func:`lyapunov_weights`."""
    K1 = error_dynamics(kp, kd)
    return solve_continuous_lyapunov(K1.T, -lyapunov_weights(kp, q, rate_weight))


def error_dynamics(kp: np.ndarray, kd: np.ndarray) -> np.ndarray:
    K1 = np.zeros((N_INPUTS, N_INPUTS))
    K1[:6, 6:] = np.eye(6)
    K1[6:, :6] = -np.diag(kp)
    K1[6:, 6:] = -np.diag(kd)
    return K1


def rbf_centres(pose_scale: float, rate_scale: float, normalised: bool = False) -> np.ndarray:
    """Centres (12, 5): node j sits at grid_j * scale on every input (errors, then rates); at
    grid_j for normalised inputs."""
    scale = np.ones(12) if normalised else np.r_[np.full(6, pose_scale), np.full(6, rate_scale)]
    return np.ascontiguousarray(scale[:, None] * NODE_GRID[None, :])


def adaptation_gain(
    P: np.ndarray, kp: np.ndarray, theta0: np.ndarray, rate_per_s: float
) -> np.ndarray:
    """G = diag(gamma Kp_k / (|Theta0|^2 P[k, 6+k])) (see the module docstring)."""
    coupling = np.array([P[k, 6 + k] for k in range(6)])
    return np.diag(rate_per_s * kp / (float(theta0 @ theta0) * coupling))


def make_gains(
    kp: np.ndarray,
    kd: np.ndarray,
    q: float,
    pose_scale: float,
    rate_scale: float,
    widths: np.ndarray,
    gamma: float,
    sigma: float,
    torque_limit_N_m: float,
    mode: str,
    tension_handling: str,
    t_min_N: float,
    t_max_N: float,
    compensate_gravity: bool = True,
    q_rate_weight: float = 1.0,
    motor_damping_N_m_s_per_rad: float = 0.0,
    rbf_inputs: str = "raw",
    gamma_composite: float = 0.0,
    filter_rate_per_s: float = 1000.0,
) -> ControllerGains:
    """All controller constants; ``gamma`` and ``gamma_composite`` are adaptation rates in 1/s;
    ``widths`` are in the units of the RBF inputs (raw or normalised, see the module docstring)."""
    kp, kd = np.asarray(kp, dtype=float), np.asarray(kd, dtype=float)
    P = lyapunov_matrix(kp, kd, q, q_rate_weight)
    normalised = rbf_inputs == "normalised"
    centres, widths = (
        rbf_centres(pose_scale, rate_scale, normalised),
        np.asarray(widths, dtype=float),
    )
    theta0 = rbf_activation(np.zeros(N_INPUTS), centres, widths)
    G = adaptation_gain(P, kp, theta0, gamma)
    x_scale = np.r_[np.full(6, pose_scale), np.full(6, rate_scale)].astype(float)
    composite = mode == "rbf_pd_composite"
    return ControllerGains(
        kp,
        kd,
        P,
        centres,
        widths,
        np.ascontiguousarray(G),
        float(sigma),
        x_scale,
        float(torque_limit_N_m),
        mode in ("rbf_pd", "rbf_pd_composite"),
        tension_handling == "bounded",
        float(t_min_N),
        float(t_max_N),
        bool(compensate_gravity),
        float(motor_damping_N_m_s_per_rad),
        normalised,
        composite,
        float(gamma_composite) / float(theta0 @ theta0) if composite else 0.0,
        float(filter_rate_per_s),
    )


@kernel
def rbf_activation(x: np.ndarray, centres: np.ndarray, widths: np.ndarray) -> np.ndarray:
    theta = np.empty(centres.shape[1])
    for j in range(centres.shape[1]):
        d = 0.0
        for i in range(x.shape[0]):
            d += (x[i] - centres[i, j]) ** 2
        theta[j] = math.exp(-d / (2.0 * widths[j] ** 2))
    return theta


@kernel
def network_inputs(x: np.ndarray, gains: ControllerGains) -> np.ndarray:
    """What the RBF nodes see: x itself, or tanh(x / scale) (normalised)."""
    if not gains.normalised:
        return x
    xn = np.empty(x.shape[0])
    for i in range(x.shape[0]):
        xn[i] = math.tanh(x[i] / gains.x_scale[i])
    return xn


@kernel
def adapt_weights(
    xi: np.ndarray,
    theta: np.ndarray,
    x: np.ndarray,
    P: np.ndarray,
    G: np.ndarray,
    sigma: float,
    x_scale: np.ndarray,
    dt: float,
) -> None:
    """xi += dt * (Theta x^T P K2 G - sigma |x / x_scale| xi), in place; P K2 = P[:, 6:]."""
    n = xi.shape[1]
    xPK2 = np.zeros(n)
    for c in range(n):
        for i in range(x.shape[0]):
            xPK2[c] += x[i] * P[i, n + c]
    nx = 0.0
    for i in range(x.shape[0]):
        nx += (x[i] / x_scale[i]) ** 2
    leak = sigma * math.sqrt(nx)
    for k in range(n):
        gG = 0.0
        for c in range(n):
            gG += xPK2[c] * G[c, k]
        for j in range(xi.shape[0]):
            xi[j, k] += dt * (theta[j] * gG - leak * xi[j, k])


@kernel
def control_step(
    Xd: np.ndarray,
    dXd: np.ndarray,
    ddXd: np.ndarray,
    X: np.ndarray,
    dX: np.ndarray,
    dtheta: np.ndarray,
    xi: np.ndarray,
    memory: np.ndarray,
    gains: ControllerGains,
    model: PlantModel,
    dt: float,
    tau: np.ndarray,
    T_cmd: np.ndarray,
    z_hat: np.ndarray,
    e: np.ndarray,
    zeta: np.ndarray,
) -> tuple[bool, bool, float, float, bool]:
    """One control sample. Writes tau (m,), T_cmd (m,), z_hat (6,), e (6,) and zeta (6,), the
    uncertainty of the step that ended now (zero at the first); advances xi and ``memory``
    (wdpr.uncertainty: what the next step needs, and the composite law's filters).

    ``dtheta`` (m,): measured motor speeds, used only by the motor-speed damping.

    Returns (saturated, tension_feasible, tension_margin_N, weight_norm, torques_finite):
    weight_norm is |Xi|_F after the step; torques_finite is False when any torque is NaN or
    infinite (a state or a Jacobian that is no longer usable), which clipping cannot catch.
    """
    mu = model.mu_m_per_rad
    M0 = model.motor_inertia_kg_m2
    D0 = model.motor_damping_N_m_s_per_rad
    x = np.empty(N_INPUTS)
    for i in range(6):
        e[i] = X[i] - Xd[i]
        x[i] = e[i]
        x[6 + i] = dX[i] - dXd[i]
    theta = rbf_activation(network_inputs(x, gains), gains.centres, gains.widths)
    A, B, C, D_g, J, Jd = nominal_model_and_jacobians(X, dX, model)
    n = J.shape[1]
    eta = np.empty(n)
    measured = measured_uncertainty(memory, dX, zeta, eta)
    accel = np.empty(n)
    a_hat = np.zeros(n)
    u = np.empty(n)
    for k in range(n):  # a_hat = Xi^T Theta, accel = Xd'' - Kd e' - Kp e
        if gains.learn:
            for j in range(theta.shape[0]):
                a_hat[k] += xi[j, k] * theta[j]
        accel[k] = ddXd[k] - gains.kd[k] * x[6 + k] - gains.kp[k] * x[k]
    for k in range(n):  # z_hat = A a_hat, u = A accel + B X' + C - z_hat [- D_g]   (eq. 15)
        z, uk = 0.0, C[k]
        for c in range(n):
            z += A[k, c] * a_hat[c]
            uk += A[k, c] * accel[c] + B[k, c] * dX[c]
        z_hat[k] = z
        u[k] = uk - z - D_g[k] if gains.compensate_gravity else uk - z
    JtJ = np.zeros((n, n))
    for i in range(J.shape[0]):  # J^T J, lower triangle (all the Cholesky factorisation reads)
        for a in range(n):
            for b in range(a + 1):
                JtJ[a, b] += J[i, a] * J[i, b]
    spd_solve_in_place(JtJ, u)  # (J^T)^+ u = J (J^T J)^-1 u: J has full column rank
    Ldd = np.empty(J.shape[0])
    Ld = np.empty(J.shape[0])
    for i in range(J.shape[0]):  # tau = J (J^T J)^-1 u, L'' = J accel + J' X', L' = J X'
        t, dd, d = 0.0, 0.0, 0.0
        for c in range(n):
            t += J[i, c] * u[c]
            dd += J[i, c] * accel[c] + Jd[i, c] * dX[c]
            d += J[i, c] * dX[c]
        tau[i], Ldd[i], Ld[i] = t, dd, d
    for i in range(tau.shape[0]):
        T_cmd[i] = (tau[i] + M0[i] / mu * Ldd[i] + D0[i] / mu * Ld[i]) / mu
    feasible, margin = True, np.nan
    if gains.bounded:
        S = structure_matrix(model.frame_points_m, model.platform_points_m, X)
        w = np.zeros(n)  # S T_cmd, the wrench the tensions must keep
        for a in range(n):
            for i in range(T_cmd.shape[0]):
                w[a] += S[a, i] * T_cmd[i]
        T_new, feasible, margin = bounded_tensions(
            S, w, gains.t_min_N, gains.t_max_N, gains.t_min_N
        )
        T_cmd[:] = T_new
        for i in range(tau.shape[0]):
            tau[i] = mu * T_cmd[i] - M0[i] / mu * Ldd[i] - D0[i] / mu * Ld[i]
    if gains.motor_damping_N_m_s_per_rad > 0.0:
        for i in range(tau.shape[0]):
            dtheta_ref = 0.0
            for c in range(n):
                dtheta_ref -= J[i, c] * dXd[c] / mu
            tau[i] -= gains.motor_damping_N_m_s_per_rad * (dtheta[i] - dtheta_ref)
    saturated, finite = False, True
    for i in range(tau.shape[0]):
        if not math.isfinite(tau[i]):
            finite = False
        elif abs(tau[i]) > gains.torque_limit_N_m:
            tau[i] = math.copysign(gains.torque_limit_N_m, tau[i])
            saturated = True
    if gains.learn:
        adapt_weights(xi, theta, x, gains.P, gains.G, gains.sigma, gains.x_scale, dt)
        if gains.composite and measured:
            composite_update(xi, memory, eta, gains.composite_gain, gains.filter_rate_per_s, dt)
    a_nom = np.empty(n)
    nominal_acceleration(A, B, C, D_g, J, dX, tau, gains.compensate_gravity, a_nom)
    remember_step(memory, A, a_nom, dX, theta, dt)
    norm2 = 0.0
    for j in range(xi.shape[0]):
        for k in range(xi.shape[1]):
            norm2 += xi[j, k] * xi[j, k]
    return saturated, feasible, margin, math.sqrt(norm2), finite


def sampled_spectral_radius(kp: float, kd: float, h: float) -> float:
    """Spectral radius of one axis of the sampled loop: a double integrator (the model-based law
    cancels the rest) under PD with zero-order hold, e_{k+1} = (A_d - B_d [Kp, Kd]) e_k."""
    A_d = np.array([[1.0, h], [0.0, 1.0]])
    B_d = np.array([[0.5 * h * h], [h]])
    return float(max(abs(np.linalg.eigvals(A_d - B_d @ np.array([[kp, kd]])))))


def max_stable_step_s(kp: np.ndarray, kd: np.ndarray, tol_s: float = 1e-7) -> float:
    """Largest communication step at which every axis of the sampled loop is stable (bisection)."""

    def stable(h: float) -> bool:
        return all(sampled_spectral_radius(p, d, h) < 1.0 for p, d in zip(kp, kd, strict=True))

    lo, hi = 0.0, 1.0
    while not stable(hi):
        hi *= 0.5
        if hi < tol_s:
            return 0.0
    lo, hi = hi, hi * 2.0
    while hi - lo > tol_s:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if stable(mid) else (lo, mid)
    return lo
