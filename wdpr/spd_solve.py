"""Solving small symmetric positive-definite systems A x = b in place, by Cholesky (A = L L^T).

The hot kernels solve 6x6 systems (mass matrices, J^T J, S S^T) a few times per step. numba's
np.linalg.solve goes through LAPACK with copies and checks that cost more than the solve itself
(0.5 us for 6x6); these loops cost a fifth of that and allocate nothing.

A matrix that is not positive definite (or not finite) makes the factorisation fail: it returns
False and fills the factor with NaN, so that every solution built from it is NaN and the callers'
finiteness checks report it where it matters (a plant that diverged, a torque that is not finite).
"""

from __future__ import annotations

import math

import numpy as np

from wdpr.jit import kernel


@kernel
def cholesky_in_place(A: np.ndarray) -> bool:
    """Overwrite the lower triangle of the SPD matrix A (n, n) with L, A = L L^T.

    The strict upper triangle is left as it was. Returns False (and A all NaN) when A is not
    positive definite to working precision.
    """
    n = A.shape[0]
    for j in range(n):
        d = A[j, j]
        for k in range(j):
            d -= A[j, k] * A[j, k]
        if not (d > 0.0 and math.isfinite(d)):  # also catches NaN
            A[:, :] = np.nan
            return False
        d = math.sqrt(d)
        A[j, j] = d
        for i in range(j + 1, n):
            s = A[i, j]
            for k in range(j):
                s -= A[i, k] * A[j, k]
            A[i, j] = s / d
    return True


@kernel
def forward_substitute_in_place(L: np.ndarray, b: np.ndarray) -> None:
    """Overwrite b (n,) with L^-1 b, L from :func:`cholesky_in_place`."""
    n = L.shape[0]
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= L[i, k] * b[k]
        b[i] = s / L[i, i]


@kernel
def back_substitute_in_place(L: np.ndarray, b: np.ndarray) -> None:
    """Overwrite b (n,) with L^-T b, L from :func:`cholesky_in_place`."""
    n = L.shape[0]
    for i in range(n - 1, -1, -1):
        s = b[i]
        for k in range(i + 1, n):
            s -= L[k, i] * b[k]
        b[i] = s / L[i, i]


@kernel
def cholesky_solve_in_place(L: np.ndarray, b: np.ndarray) -> None:
    """Overwrite b (n,) with x solving L L^T x = b, L from :func:`cholesky_in_place`."""
    forward_substitute_in_place(L, b)
    back_substitute_in_place(L, b)


@kernel
def spd_solve_in_place(A: np.ndarray, b: np.ndarray) -> bool:
    """b <- A^-1 b for SPD A (n, n), which is overwritten by its factor. False if A is not SPD
    (b is then NaN)."""
    ok = cholesky_in_place(A)
    cholesky_solve_in_place(A, b)
    return ok
