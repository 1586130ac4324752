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

from .jit import kernel
from .spd_solve import cholesky_in_place, cholesky_solve_in_place

REDUNDANCY = 2
FEASIBILITY_TOLERANCE_N = 1e-9


@kernel
def null_space_split(S: np.ndarray, w: np.ndarray):
    """(T_p, N): minimum-norm solution S^T (S S^T)^-1 w and an orthonormal null-space basis (m, m-6).

    N comes from the projector I - S^T (S S^T)^-1 S, whose range is the null space: Gram-Schmidt
    on its largest columns. Needs S of full row rank (checked by the callers' feasibility study
    through cond(S)); no SVD, so it is cheap enough for every control step. S S^T is factored
    once (Cholesky) for w and the m columns of S.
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
    X = np.empty((m, k))  # row j: (S S^T)^-1 S[:, j]
    for j in range(m):
        for a in range(k):
            X[j, a] = S[a, j]
        cholesky_solve_in_place(F, X[j])
    Tp = np.empty(m)
    proj = np.empty((m, m))
    for i in range(m):
        t = 0.0
        for a in range(k):
            t += S[a, i] * y[a]
        Tp[i] = t
        for j in range(m):
            p = 1.0 if i == j else 0.0
            for a in range(k):
                p -= S[a, i] * X[j, a]
            proj[i, j] = p
    r = m - k
    basis = np.zeros((r, m))  # rows: contiguous vectors for the dot products
    v = np.empty(m)
    for c in range(r):
        best, best_norm = 0, -1.0
        for j in range(m):
            nv = _orthogonal_part(proj[j], basis, c, v)  # proj is symmetric: row j is column j
            if nv > best_norm:
                best, best_norm = j, nv
        nv = _orthogonal_part(proj[best], basis, c, v)
        for i in range(m):
            basis[c, i] = v[i] / nv
    return Tp, np.ascontiguousarray(basis.T)


@kernel
def _orthogonal_part(p: np.ndarray, basis: np.ndarray, c: int, v: np.ndarray) -> float:
    """v <- p minus its projections on basis rows 0..c-1 (in turn); returns |v|."""
    m = p.shape[0]
    for i in range(m):
        v[i] = p[i]
    for q in range(c):
        d = 0.0
        for i in range(m):
            d += basis[q, i] * v[i]
        for i in range(m):
            v[i] -= d * basis[q, i]
    n = 0.0
    for i in range(m):
        n += v[i] * v[i]
    return np.sqrt(n)


@kernel
def min_norm_tensions(S: np.ndarray, w: np.ndarray) -> np.ndarray:
    """T = S^+ w (may be negative)."""
    return null_space_split(S, w)[0]


@kernel
def _constraint_rows(Tp, N, t_min, t_max):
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
def _margin_from_split(Tp, N, t_min, t_max):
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
                t = (g[a, 0] * (g[b, 1] * h[c] - h[b] * g[c, 1]) - g[a, 1] * (g[b, 0] * h[c] - h[b] * g[c, 0])
                     + h[a] * (g[b, 0] * g[c, 1] - g[b, 1] * g[c, 0])) / det
                if t <= best_t:
                    continue
                z0 = (h[a] * (g[b, 1] * g[c, 2] - g[b, 2] * g[c, 1]) - g[a, 1] * (h[b] * g[c, 2] - g[b, 2] * h[c])
                      + g[a, 2] * (h[b] * g[c, 1] - g[b, 1] * h[c])) / det
                z1 = (g[a, 0] * (h[b] * g[c, 2] - g[b, 2] * h[c]) - h[a] * (g[b, 0] * g[c, 2] - g[b, 2] * g[c, 0])
                      + g[a, 2] * (g[b, 0] * h[c] - h[b] * g[c, 0])) / det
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
def tension_margin(S: np.ndarray, w: np.ndarray, t_min: float, t_max: float):
    """(margin_N, T): the best achievable margin to the bounds and the tensions that reach it."""
    Tp, N = null_space_split(S, w)
    return _margin_from_split(Tp, N, t_min, t_max)


@kernel
def _is_feasible(Tp, N, lam0, lam1, t_min, t_max, tol) -> bool:
    for i in range(Tp.shape[0]):
        Ti = Tp[i] + N[i, 0] * lam0 + N[i, 1] * lam1
        if Ti < t_min - tol or Ti > t_max + tol:
            return False
    return True


@kernel
def bounded_tensions(S: np.ndarray, w: np.ndarray, t_min: float, t_max: float, t_ref: float):
    """(T, feasible, margin_N): T closest to t_ref within [t_min, t_max] with S T = w.

    Feasible: margin_N is the margin of that T to its bounds (>= 0). When no such T exists, T
    is the max-margin solution (it violates the bounds by -margin_N at most) and feasible is
    False. The margin LP (the costly part) runs only in that case.
    """
    Tp, N = null_space_split(S, w)
    m = Tp.shape[0]
    lam_star = N.T @ (np.full(m, t_ref) - Tp)
    tol = FEASIBILITY_TOLERANCE_N * max(1.0, abs(t_max))
    if _is_feasible(Tp, N, lam_star[0], lam_star[1], t_min, t_max, tol):
        T = Tp + N @ lam_star
        return T, True, _solution_margin(T, t_min, t_max)
    # Edge lines: N_i . lam = bound - Tp_i for each wire and each bound.
    n_lines = 2 * m
    nrm = np.empty((n_lines, 2))
    off = np.empty(n_lines)
    for i in range(m):
        for j in range(2):
            nrm[2 * i + j, 0] = N[i, 0]
            nrm[2 * i + j, 1] = N[i, 1]
            off[2 * i + j] = (t_min if j == 0 else t_max) - Tp[i]
    best_d = np.inf
    best = np.zeros(2)
    for a in range(n_lines):
        nn = nrm[a, 0] ** 2 + nrm[a, 1] ** 2
        if nn < 1e-24:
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
    T = Tp + N @ best
    return T, True, _solution_margin(T, t_min, t_max)


@kernel
def _solution_margin(T, t_min, t_max) -> float:
    worst = np.inf
    for i in range(T.shape[0]):
        worst = min(worst, T[i] - t_min, t_max - T[i])
    return max(worst, 0.0)
