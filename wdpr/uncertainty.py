"""The uncertainty zeta the network must learn, measured step by step, and the composite law's
prediction term that learns from it.

zeta (eq. 7) is what the controller's nominal model misses along the motion that happened:

    zeta = A0 X'' + B0 X' + C0 - D_g0 - J^T tau        (units of eq. 4; D_g0 only if compensated)

Over one step [t_k, t_k + h] of held torques the controller knows everything on the right but
X''. The measured velocity's increment over the step gives its mean, (X'_{k+1} - X'_k) / h, so
at t_{k+1} the controller knows the step's residual exactly up to the O(h) variation of A0, B0,
C0, J over the step. In acceleration units (what the network outputs, see wdpr.controller),

    eta_k = A0^-1 zeta_k = (X'_{k+1} - X'_k) / h - a_nom_k,
    a_nom_k = A0^-1 (J^T tau_k - B0 X'_k - C0 + D_g0),

a_nom_k being the acceleration the nominal model predicts for the torques that were applied
(after tension handling, damping and clipping). eta_k is "the true uncertainty in the
controller's units": with an exact model and no disturbance it is zero, bit for bit up to the
step's curvature.

Composite adaptation (Slotine and Li, Automatica 25(4), 1989). The tracking law adapts from
x = [e; e'] only, so the estimate converges no faster than the tracking error lets it. The
prediction term adapts from the error of the network's own prediction of eta as well. Both eta
and the regressor Theta pass through the same first-order filter F(s) = lambda / (s + lambda)
(zero-order hold, alpha = 1 - exp(-lambda h)), so no acceleration signal is differentiated: the
one-step velocity increment is an integral of the measured rate's derivative, and F smooths it;
the filtered prediction error is

    e_p = F[eta] - Xi^T F[Theta]      (6,: one per axis)

and the law adds  Xi' += g_c F[Theta] e_p^T,  g_c = gamma_c / |Theta(0)|^2, so ``gamma_c`` (1/s)
is the rate at which the prediction converges on every axis. Lyapunov: with the tracking law's
V = x^T P x + sum_k Xi~_k^T Xi~_k / G_kk (wdpr.controller), F[eta] = Xi*^T F[Theta] + eps_f gives
a contribution -2 sum_k (g_c / G_kk) ((Xi~_k^T F[Theta])^2 + eps_f,k Xi~_k^T F[Theta]) to V':
negative outside a ball set by the filtered approximation error, for any g_c > 0 (G is diagonal,
so each axis' term has its own positive ratio). Discrete time (explicit Euler on the weights):
per axis the prediction error contracts by 1 - h g_c |F[Theta]|^2 a step, stable while
gamma_c h |F[Theta]|^2 / |Theta(0)|^2 < 2; with normalised RBF inputs |Theta|^2 stays within
[0.26, 1] |Theta(0)|^2 (see wdpr.controller), so gamma_c < 2 / h is the limit where it matters,
at small errors (4000 1/s at 0.5 ms). Measured on the default scenario's uncertainty
(tests/core/test_composite.py): stable at 0.5 x that limit, ringing from about 0.9 x, diverged at
1.5 x. The default, 1000 1/s with lambda = 2000 1/s, is a quarter of the limit and enters the
+/-0.025 band in 5-7 ms.
"""

from __future__ import annotations

import math

import numpy as np

from wdpr.jit import kernel
from wdpr.spd_solve import spd_solve_in_place

# The controller's memory between steps (one float64 array, part of the FMU state)
HAS_PREVIOUS = 0  # 1 once a step has been taken
STEP_PREVIOUS = 1  # h of that step
A_PREVIOUS = slice(2, 38)  # A0 at its start, row-major 6x6
A_NOM_PREVIOUS = slice(38, 44)  # the nominal model's acceleration for its torques
DX_PREVIOUS = slice(44, 50)  # X' at its start
THETA_PREVIOUS = slice(50, 55)  # the regressor at its start
ETA_FILTERED = slice(55, 61)  # F[eta]
THETA_FILTERED = slice(61, 66)  # F[Theta]
MEMORY_SIZE = 66


def new_memory() -> np.ndarray:
    """A controller's memory before its first step."""
    return np.zeros(MEMORY_SIZE)


@kernel
def measured_uncertainty(
    memory: np.ndarray, dX: np.ndarray, zeta: np.ndarray, eta: np.ndarray
) -> bool:
    """zeta (6,, eq. 4 units) and eta (6,, acceleration units) of the step that ended now, from
    the memory of its start and the present X'. False (both zero) before the first step."""
    if memory[HAS_PREVIOUS] == 0.0:
        zeta[:] = 0.0
        eta[:] = 0.0
        return False
    h = memory[STEP_PREVIOUS]
    for k in range(6):
        eta[k] = (dX[k] - memory[44 + k]) / h - memory[38 + k]
    for k in range(6):
        z = 0.0
        for c in range(6):
            z += memory[2 + 6 * k + c] * eta[c]
        zeta[k] = z
    return True


@kernel
def nominal_acceleration(
    A: np.ndarray,
    B: np.ndarray,
    C: np.ndarray,
    D_g: np.ndarray,
    J: np.ndarray,
    dX: np.ndarray,
    tau: np.ndarray,
    compensate_gravity: bool,
    out: np.ndarray,
) -> None:
    """out = A0^-1 (J^T tau - B0 X' - C0 + D_g0): the nominal model's acceleration for tau.

    A0 = -mu M_X is negative definite (wdpr.nominal): the Cholesky solve takes -A0 and -r."""
    n = A.shape[0]
    L = np.empty((n, n))
    for a in range(n):
        r = -C[a] + (D_g[a] if compensate_gravity else 0.0)
        for i in range(J.shape[0]):
            r += J[i, a] * tau[i]
        for c in range(n):
            r -= B[a, c] * dX[c]
            L[a, c] = -A[a, c]
        out[a] = -r
    spd_solve_in_place(L, out)


@kernel
def remember_step(
    memory: np.ndarray,
    A: np.ndarray,
    a_nom: np.ndarray,
    dX: np.ndarray,
    theta: np.ndarray,
    h: float,
) -> None:
    """What the next step needs to measure this one's uncertainty."""
    memory[HAS_PREVIOUS] = 1.0
    memory[STEP_PREVIOUS] = h
    for k in range(6):
        for c in range(6):
            memory[2 + 6 * k + c] = A[k, c]
        memory[38 + k] = a_nom[k]
        memory[44 + k] = dX[k]
    for j in range(theta.shape[0]):
        memory[50 + j] = theta[j]


@kernel
def composite_update(
    xi: np.ndarray,
    memory: np.ndarray,
    eta: np.ndarray,
    gain: float,
    filter_rate_per_s: float,
    dt: float,
) -> None:
    """Advance F[eta] and F[Theta] by the step that ended, then xi += dt g_c F[Theta] e_p^T."""
    alpha = 1.0 - math.exp(-filter_rate_per_s * memory[STEP_PREVIOUS])
    nodes = xi.shape[0]
    for k in range(6):
        memory[55 + k] += alpha * (eta[k] - memory[55 + k])
    for j in range(nodes):
        memory[61 + j] += alpha * (memory[50 + j] - memory[61 + j])
    for k in range(6):
        prediction = 0.0
        for j in range(nodes):
            prediction += xi[j, k] * memory[61 + j]
        e_p = memory[55 + k] - prediction
        for j in range(nodes):
            xi[j, k] += dt * gain * memory[61 + j] * e_p
