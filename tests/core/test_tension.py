import numpy as np
import pytest
from scipy.optimize import linprog, nnls

from tests.core.conftest import random_pose
from wdpr.kinematics import structure_matrix
from wdpr.tension import bounded_tensions, min_norm_tensions, null_space_split, tension_margin


def lp_feasible(S, w, t_min, t_max):
    """Independent check: does any T with S T = w, t_min <= T <= t_max exist? (HiGHS LP)"""
    res = linprog(
        np.zeros(S.shape[1]), A_eq=S, b_eq=w, bounds=[(t_min, t_max)] * S.shape[1], method="highs"
    )
    return res.status == 0


def lp_margin(S, w, t_min, t_max):
    """Independent max-margin LP over (T, t)."""
    m = S.shape[1]
    c = np.zeros(m + 1)
    c[-1] = -1.0
    A_ub = np.vstack(
        [np.hstack([-np.eye(m), np.ones((m, 1))]), np.hstack([np.eye(m), np.ones((m, 1))])]
    )
    b_ub = np.concatenate([np.full(m, -t_min), np.full(m, t_max)])
    A_eq = np.hstack([S, np.zeros((6, 1))])
    res = linprog(
        c, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=w, bounds=[(None, None)] * (m + 1), method="highs"
    )
    return -res.fun


def test_min_norm_distribution_is_the_pseudo_inverse(model, rng):
    S = structure_matrix(model.frame_points_m, model.platform_points_m, random_pose(rng))
    w = rng.normal(size=6)
    np.testing.assert_allclose(min_norm_tensions(S, w), np.linalg.pinv(S) @ w, atol=1e-9)


def test_null_space_basis_is_orthonormal_and_spans_the_null_space_of_s(model, rng):
    for _ in range(50):
        S = structure_matrix(
            model.frame_points_m, model.platform_points_m, random_pose(rng, 0.15, 0.4)
        )
        w = rng.normal(size=6)
        Tp, N = null_space_split(S, w)
        assert N.shape == (8, 2) and N.flags.c_contiguous
        np.testing.assert_allclose(N.T @ N, np.eye(2), atol=1e-12)
        np.testing.assert_allclose(S @ N, 0.0, atol=1e-12)
        svd_null = np.linalg.svd(S)[2][6:].T
        np.testing.assert_allclose(N @ N.T, svd_null @ svd_null.T, atol=1e-10)  # the same projector
        np.testing.assert_allclose(Tp, np.linalg.pinv(S) @ w, atol=1e-10)


def test_bounded_distribution_meets_wrench_and_bounds_exactly_when_lp_says_feasible(model, rng):
    counts = {True: 0, False: 0}
    for _ in range(300):
        S = structure_matrix(
            model.frame_points_m, model.platform_points_m, random_pose(rng, 0.15, 0.4)
        )
        T_true = rng.uniform(-30.0, 120.0, 8)
        w = S @ T_true
        T, feasible, margin = bounded_tensions(S, w, 5.0, 100.0, 5.0)
        assert feasible == lp_feasible(S, w, 5.0, 100.0)
        counts[feasible] += 1
        if feasible:
            np.testing.assert_allclose(S @ T, w, atol=1e-8)
            assert np.all(T >= 5.0 - 1e-7) and np.all(T <= 100.0 + 1e-7)
            # margin of this T, not the best
            assert 0.0 <= margin <= lp_margin(S, w, 5.0, 100.0) + 1e-6
        else:
            assert margin == pytest.approx(lp_margin(S, w, 5.0, 100.0), abs=1e-6)
            assert margin < 0
    assert counts[True] > 20 and counts[False] > 20  # both branches exercised


def test_bounded_distribution_is_the_qp_optimum(model, rng):
    """No feasible point of the null-space polygon is closer to T_ref (checked on a dense grid)."""
    S = structure_matrix(model.frame_points_m, model.platform_points_m, random_pose(rng))
    w = S @ rng.uniform(20.0, 60.0, 8)
    T, feasible, _ = bounded_tensions(S, w, 5.0, 100.0, 5.0)
    assert feasible
    N = np.linalg.svd(S)[2][6:].T
    grid = np.linspace(-200, 200, 401)
    L0, L1 = np.meshgrid(grid, grid)
    candidates = T[None, :] + L0.reshape(-1, 1) * N[:, 0] + L1.reshape(-1, 1) * N[:, 1]
    ok = np.all((candidates >= 5.0) & (candidates <= 100.0), axis=1)
    best_grid = np.min(np.sum((candidates[ok] - 5.0) ** 2, axis=1))
    assert np.sum((T - 5.0) ** 2) <= best_grid + 1e-9


def kkt_residual(S, T, t_min, t_max, t_ref, active_tol=1e-7):
    """Independent certificate that T minimises |T - t_ref|^2 over S T = w within the bounds:
    the gradient's null-space part must be a non-negative combination of the active bounds'
    outward normals (N from the SVD, multipliers by NNLS). Returns the residual (0: optimal)."""
    N = np.linalg.svd(S)[2][6:].T
    g = N.T @ (T - t_ref)
    lower, upper = t_min + active_tol > T, t_max - active_tol < T
    normals = np.hstack([-N[lower].T, N[upper].T])  # d(T_i)/d(lam), pointing out of the bounds
    if normals.shape[1] == 0:
        return float(np.linalg.norm(g))
    return float(nnls(normals, -g)[1])


def test_bounded_distribution_is_the_qp_optimum_on_edges_and_vertices(model, rng):
    """Where the unbounded optimum violates one bound, several, or both ends (the optimum on an
    edge or a vertex of the null-space polygon, at lower or upper bounds): feasible and
    optimal by the KKT conditions."""
    actives = set()
    for _ in range(300):
        S = structure_matrix(
            model.frame_points_m, model.platform_points_m, random_pose(rng, 0.15, 0.4)
        )
        w = S @ rng.uniform(-10.0, 110.0, 8)
        t_ref = float(rng.choice([5.0, 50.0, 100.0]))
        T, feasible, _ = bounded_tensions(S, w, 5.0, 100.0, t_ref)
        if not feasible:
            continue
        np.testing.assert_allclose(S @ T, w, atol=1e-8)
        assert np.all(T >= 5.0 - 1e-7) and np.all(T <= 100.0 + 1e-7)
        assert kkt_residual(S, T, 5.0, 100.0, t_ref) < 1e-6 * max(1.0, np.linalg.norm(T - t_ref))
        actives.add((int(np.sum(T < 5.0 + 1e-7)), int(np.sum(T > 100.0 - 1e-7))))
    assert {n_low + n_up for n_low, n_up in actives} >= {0, 1, 2}  # interior, edges and vertices
    assert any(n_up for _, n_up in actives) and any(n_low for n_low, _ in actives)


def test_margin_reports_how_far_bounds_are_from_feasible(model):
    pose = np.array([0.0, 0.0, -0.582, 0.0, 0.0, 0.0])
    S = structure_matrix(model.frame_points_m, model.platform_points_m, pose)
    w = np.array([0.0, 0.0, 1.5 * 9.81, 0.0, 0.0, 0.0])
    margin, T = tension_margin(S, w, 5.0, 500.0)
    np.testing.assert_allclose(S @ T, w, atol=1e-9)
    assert np.min(np.minimum(T - 5.0, 500.0 - T)) == pytest.approx(margin, abs=1e-9)
    assert margin == pytest.approx(lp_margin(S, w, 5.0, 500.0), abs=1e-6)
