"""Tension distribution: which wire tensions T produce the wrench w = S T.

An 8-wire, 6-DOF robot has redundancy r = 2: every solution is T = T_p + N lam, with T_p the
minimum-norm solution S^+ w and N (m x 2) an orthonormal basis of the null space of S.

* ``min_norm_tensions``: the paper's pseudo-inverse distribution (eq. 15), no bounds.
* ``bounded_tensions``: the T closest to T_ref with T_min <= T <= T_max. With r = 2 the bounds
  are 2m half-planes in the lam plane, the feasible set is a convex polygon, and the QP
  min |T - T_ref|^2 = |lam - lam*|^2 + const is solved exactly: the optimum is lam* itself, its
  projection on one edge line, or a vertex (two lines), whichever is feasible and closest.
* ``tension_margin``: the LP  max t  s.t.  T_min + t <= T_p + N lam <= T_max - t.  t > 0 means
  strictly feasible; t < 0 is how many newtons the bounds lack. Its optimum is a vertex of three
  active constraints in (lam, t), found by enumeration.

All three are exact (no iteration, no tolerance beyond round-off) and compile with numba.
"""

from __future__ import annotations

import numpy as np

from wdpr.jit import kernel
from wdpr.spd_solve import (
    back_substitute_in_place,
    cholesky_in_place,
    cholesky_solve_in_place,
    forward_substitute_in_place,
)

REDUNDANCY = 2
FEASIBILITY_TOLERANCE_N = 1e-9


@kernel
def null_space_split(S: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(T_p, N): minimum-norm solution S^T (S S^T)^-1 w and an orthonormal null-space basis (m, m-6).

    N spans the range of the projector P = I - S^T (S S^T)^-1 S: greedy Gram-Schmidt on its
    columns, each time the column with the largest part not yet in the basis. That part's squared
    norm is known without forming P (P is symmetric and idempotent): P_jj minus the squares of
    row j of the basis found so far, and P_jj = 1 - |L^-1 S[:, j]|^2 with S S^T = L L^T. So only
    the m - 6 chosen columns are built. Needs S of full row rank (checked by the callers'
    feasibility study through cond(S)); no SVD, so it is cheap enough for every control step.
    """
    k, m = S.shape
    F = np.zeros((k, k))
    for a in range(k):
        for b in range(a + 1):
            for i in range(m):
                F[a, b] += S[a, i] * S[b, i]
    cholesky_in_place(F)
    y = w.copy()
    cholesky_solve_in_place(F, y)
    Tp = np.empty(m)
    Z = np.empty((m, k))  # row j: L^-1 S[:, j]
    rest = np.empty(m)  # squared norm of the part of P's column j that the basis does not hold yet
    for j in range(m):
        t, z2 = 0.0, 0.0
        for a in range(k):
            t += S[a, j] * y[a]
            Z[j, a] = S[a, j]
        Tp[j] = t
        forward_substitute_in_place(F, Z[j])
        for a in range(k):
            z2 += Z[j, a] * Z[j, a]
        rest[j] = 1.0 - z2
    r = m - k
    N = np.empty((m, r))
    v = np.empty(m)
    for c in range(r):
        best = 0
        for j in range(1, m):
            if rest[j] > rest[best]:
                best = j
        x = Z[best]  # becomes (S S^T)^-1 S[:, best]; Z[best] is not needed again
        back_substitute_in_place(F, x)
        for i in range(m):  # v = P e_best
            p = 1.0 if i == best else 0.0
            for a in range(k):
                p -= S[a, i] * x[a]
            v[i] = p
        for q in range(c):
            d = 0.0
            for i in range(m):
                d += N[i, q] * v[i]
            for i in range(m):
                v[i] -= d * N[i, q]
        nv = 0.0
        for i in range(m):
            nv += v[i] * v[i]
        nv = np.sqrt(nv)
        for i in range(m):
            N[i, c] = v[i] / nv
            rest[i] -= N[i, c] * N[i, c]
        rest[best] = -np.inf  # taken (round-off could leave it the largest)
    return Tp, N


@kernel
def min_norm_tensions(S: np.ndarray, w: np.ndarray) -> np.ndarray:
    """T = S^+ w (may be negative)."""
    return null_space_split(S, w)[0]


@kernel
def _constraint_rows(
    Tp: np.ndarray, N: np.ndarray, t_min: float, t_max: float
) -> tuple[np.ndarray, np.ndarray]:
    """Rows g . [lam1, lam2, t] <= h of the margin LP (2m rows)."""
    m = Tp.shape[0]
    g = np.empty((2 * m, 3))
    h = np.empty(2 * m)
    for i in range(m):
        g[2 * i, 0] = -N[i, 0]
        g[2 * i, 1] = -N[i, 1]
        g[2 * i, 2] = 1.0
        h[2 * i] = Tp[i] - t_min
        g[2 * i + 1, 0] = N[i, 0]
        g[2 * i + 1, 1] = N[i, 1]
        g[2 * i + 1, 2] = 1.0
        h[2 * i + 1] = t_max - Tp[i]
    return g, h


@kernel
def _margin_from_split(
    Tp: np.ndarray, N: np.ndarray, t_min: float, t_max: float
) -> tuple[float, np.ndarray]:
    g, h = _constraint_rows(Tp, N, t_min, t_max)
    n = g.shape[0]
    best_t = -np.inf
    best0 = 0.0
    best1 = 0.0
    tol = FEASIBILITY_TOLERANCE_N * max(1.0, abs(t_max))
    for a in range(n):
        for b in range(a + 1, n):
            # 2x2 minors of rows a, b (Cramer's rule for the 3x3 system of rows a, b, c)
            m01 = g[a, 0] * g[b, 1] - g[a, 1] * g[b, 0]
            m02 = g[a, 0] * g[b, 2] - g[a, 2] * g[b, 0]
            m12 = g[a, 1] * g[b, 2] - g[a, 2] * g[b, 1]
            for c in range(b + 1, n):
                det = g[c, 0] * m12 - g[c, 1] * m02 + g[c, 2] * m01
                if abs(det) < 1e-12:
                    continue
                # z = A^-1 [h_a, h_b, h_c] with A = rows a, b, c
                t = (
                    g[a, 0] * (g[b, 1] * h[c] - h[b] * g[c, 1])
                    - g[a, 1] * (g[b, 0] * h[c] - h[b] * g[c, 0])
                    + h[a] * (g[b, 0] * g[c, 1] - g[b, 1] * g[c, 0])
                ) / det
                if t <= best_t:
                    continue
                z0 = (
                    h[a] * (g[b, 1] * g[c, 2] - g[b, 2] * g[c, 1])
                    - g[a, 1] * (h[b] * g[c, 2] - g[b, 2] * h[c])
                    + g[a, 2] * (h[b] * g[c, 1] - g[b, 1] * h[c])
                ) / det
                z1 = (
                    g[a, 0] * (h[b] * g[c, 2] - g[b, 2] * h[c])
                    - h[a] * (g[b, 0] * g[c, 2] - g[b, 2] * g[c, 0])
                    + g[a, 2] * (g[b, 0] * h[c] - h[b] * g[c, 0])
                ) / det
                ok = True
                for k in range(n):
                    if g[k, 0] * z0 + g[k, 1] * z1 + g[k, 2] * t > h[k] + tol:
                        ok = False
                        break
                if ok:
                    best_t, best0, best1 = t, z0, z1
    T = np.empty(Tp.shape[0])
    for i in range(Tp.shape[0]):
        T[i] = Tp[i] + N[i, 0] * best0 + N[i, 1] * best1
    return best_t, T


@kernel
def tension_margin(
    S: np.ndarray, w: np.ndarray, t_min: float, t_max: float
) -> tuple[float, np.ndarray]:
    """(margin_N, T): the best achievable margin to the bounds and the tensions that reach it."""
    Tp, N = null_space_split(S, w)
    return _margin_from_split(Tp, N, t_min, t_max)


@kernel
def _is_feasible(
    Tp: np.ndarray, N: np.ndarray, lam0: float, lam1: float, t_min: float, t_max: float, tol: float
) -> bool:
    for i in range(Tp.shape[0]):
        Ti = Tp[i] + N[i, 0] * lam0 + N[i, 1] * lam1
        if Ti < t_min - tol or Ti > t_max + tol:
            return False
    return True


@kernel
def bounded_tensions(
    S: np.ndarray, w: np.ndarray, t_min: float, t_max: float, t_ref: float
) -> tuple[np.ndarray, bool, float]:
    """(T, feasible, margin_N): T closest to t_ref within [t_min, t_max] with S T = w.

    Feasible: margin_N is the margin of that T to its bounds (>= 0). When no such T exists, T
    is the max-margin solution (it violates the bounds by -margin_N at most) and feasible is
    False. The margin LP (the costly part) runs only in that case.
    """
    Tp, N = null_space_split(S, w)
    m = Tp.shape[0]
    lam_star = np.zeros(2)  # N^T (t_ref - T_p): the unbounded optimum
    for i in range(m):
        lam_star[0] += N[i, 0] * (t_ref - Tp[i])
        lam_star[1] += N[i, 1] * (t_ref - Tp[i])
    tol = FEASIBILITY_TOLERANCE_N * max(1.0, abs(t_max))
    if _is_feasible(Tp, N, lam_star[0], lam_star[1], t_min, t_max, tol):
        T = _tensions_at(Tp, N, lam_star)
        return T, True, _solution_margin(T, t_min, t_max)
    # Edge lines: N_i . lam = bound - Tp_i for each wire and each bound, written as
    # sign (N_i . lam) <= sign (bound - Tp_i) (sign -1 for the lower bound, +1 for the upper).
    # At the optimum x (lam* infeasible), lam* - x = sum mu_a sign_a N_a over the active lines,
    # mu_a >= 0, so sum mu_a viol_a = |lam* - x|^2 > 0 with viol_a = sign_a (N_a . lam* - off_a):
    # some active line is violated at lam*. Edges and vertices without one are not candidates.
    n_lines = 2 * m
    nrm = np.empty((n_lines, 2))
    off = np.empty(n_lines)
    candidate = np.empty(n_lines, dtype=np.bool_)
    for i in range(m):
        for j in range(2):
            a = 2 * i + j
            nrm[a, 0] = N[i, 0]
            nrm[a, 1] = N[i, 1]
            off[a] = (t_min if j == 0 else t_max) - Tp[i]
            viol = N[i, 0] * lam_star[0] + N[i, 1] * lam_star[1] - off[a]
            candidate[a] = (viol if j == 1 else -viol) > -tol
    best_d = np.inf
    best = np.zeros(2)
    for a in range(n_lines):
        nn = nrm[a, 0] ** 2 + nrm[a, 1] ** 2
        if nn < 1e-24 or not candidate[a]:
            continue
        step = (off[a] - nrm[a, 0] * lam_star[0] - nrm[a, 1] * lam_star[1]) / nn
        l0 = lam_star[0] + step * nrm[a, 0]
        l1 = lam_star[1] + step * nrm[a, 1]
        d = (l0 - lam_star[0]) ** 2 + (l1 - lam_star[1]) ** 2
        if d < best_d and _is_feasible(Tp, N, l0, l1, t_min, t_max, tol):
            best_d = d
            best[0] = l0
            best[1] = l1
    for a in range(n_lines):
        for b in range(a + 1, n_lines):
            if not (candidate[a] or candidate[b]):
                continue
            det = nrm[a, 0] * nrm[b, 1] - nrm[a, 1] * nrm[b, 0]
            if abs(det) < 1e-14:
                continue
            l0 = (off[a] * nrm[b, 1] - nrm[a, 1] * off[b]) / det
            l1 = (nrm[a, 0] * off[b] - off[a] * nrm[b, 0]) / det
            d = (l0 - lam_star[0]) ** 2 + (l1 - lam_star[1]) ** 2
            if d < best_d and _is_feasible(Tp, N, l0, l1, t_min, t_max, tol):
                best_d = d
                best[0] = l0
                best[1] = l1
    if best_d == np.inf:  # no feasible point (or round-off at a degenerate polygon)
        margin, T_margin = _margin_from_split(Tp, N, t_min, t_max)
        return T_margin, margin >= -tol, margin
    T = _tensions_at(Tp, N, best)
    return T, True, _solution_margin(T, t_min, t_max)


@kernel
def _tensions_at(Tp: np.ndarray, N: np.ndarray, lam: np.ndarray) -> np.ndarray:
    """T_p + N lam (a loop: numba's matrix product calls BLAS, which costs more at this size)."""
    T = np.empty(Tp.shape[0])
    for i in range(Tp.shape[0]):
        T[i] = Tp[i] + N[i, 0] * lam[0] + N[i, 1] * lam[1]
    return T


@kernel
def _solution_margin(T: np.ndarray, t_min: float, t_max: float) -> float:
    worst = np.inf
    for i in range(T.shape[0]):
        worst = min(worst, T[i] - t_min, t_max - T[i])
    return max(worst, 0.0)
