"""Forward kinematics: the pose from measured wire lengths, by Levenberg-Marquardt.

Minimises |L(X) - L_meas|^2 over X with the analytic Jacobian J (wdpr.kinematics). With 8
wires and 6 unknowns the problem is over-determined: inconsistent lengths (measurement noise)
give the least-squares pose, and the residual tells how inconsistent they were.

Converged means the step |dX| fell below ``step_tol`` (m or rad). Default 1e-12: from a start
within centimetres of the answer the solver needs 3-5 iterations.
"""

from __future__ import annotations

import numpy as np

from wdpr.errors import ForwardKinematicsError
from wdpr.jit import kernel
from wdpr.kinematics import pose_jacobian, wire_lengths

DEFAULT_STEP_TOL = 1e-12
DEFAULT_MAX_ITERATIONS = 50
DEFAULT_RESIDUAL_TOL_M = 1e-6  # RMS length residual above which a converged pose is rejected


@kernel
def levenberg_marquardt(
    B: np.ndarray,
    P: np.ndarray,
    lengths: np.ndarray,
    guess: np.ndarray,
    step_tol: float,
    max_iterations: int,
) -> tuple[np.ndarray, float, int, bool]:
    """(pose, residual_rms_m, iterations, converged)."""
    x = guess.copy()
    lam = 1e-6
    r = wire_lengths(B, P, x) - lengths
    cost = np.dot(r, r)
    for it in range(1, max_iterations + 1):
        J = pose_jacobian(B, P, x)
        JtJ = J.T @ J
        g = J.T @ r
        while True:
            A = JtJ + lam * np.diag(np.diag(JtJ) + 1e-12)
            dx = -np.linalg.solve(A, g)
            x_new = x + dx
            r_new = wire_lengths(B, P, x_new) - lengths
            cost_new = np.dot(r_new, r_new)
            if cost_new <= cost or lam > 1e12:
                break
            lam *= 10.0
        x = x_new
        r = r_new
        cost = cost_new
        lam = max(lam / 10.0, 1e-12)
        if np.sqrt(np.dot(dx, dx)) < step_tol:
            return x, np.sqrt(cost / r.shape[0]), it, True
    return x, np.sqrt(cost / r.shape[0]), max_iterations, False


def forward_kinematics(
    frame_points_m: np.ndarray,
    platform_points_m: np.ndarray,
    lengths_m: np.ndarray,
    guess: np.ndarray,
    step_tol: float = DEFAULT_STEP_TOL,
    max_iterations: int = DEFAULT_MAX_ITERATIONS,
    residual_tol_m: float = DEFAULT_RESIDUAL_TOL_M,
) -> tuple[np.ndarray, float]:
    """Pose X (6,) and RMS length residual (m) for measured ``lengths_m``; raises if not found."""
    lengths = np.asarray(lengths_m, dtype=np.float64)
    if (
        lengths.shape != (frame_points_m.shape[0],)
        or not np.all(np.isfinite(lengths))
        or np.any(lengths <= 0)
    ):
        raise ForwardKinematicsError(
            f"wire lengths {lengths!r} must be {frame_points_m.shape[0]} positive finite values",
            float("nan"),
            0,
        )
    x, rms, iterations, converged = levenberg_marquardt(
        frame_points_m,
        platform_points_m,
        lengths,
        np.asarray(guess, dtype=np.float64),
        step_tol,
        max_iterations,
    )
    if not converged:
        raise ForwardKinematicsError(f"no convergence to step < {step_tol:g}", rms, iterations)
    if rms > residual_tol_m:
        raise ForwardKinematicsError(
            f"lengths are inconsistent with any pose near the guess (tolerance {residual_tol_m:g} m)",
            rms,
            iterations,
        )
    return x, float(rms)
