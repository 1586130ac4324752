import numba
import numpy as np

from wdpr.jit import specialized
from wdpr.spd_solve import spd_solve_in_place


def test_cholesky_solve_matches_a_general_solver_on_ill_conditioned_spd_systems(rng):
    for n, cond in ((6, 1e2), (6, 1e10), (3, 1e6)):
        Q, _ = np.linalg.qr(rng.normal(size=(n, n)))
        A = Q @ np.diag(np.geomspace(1.0, cond, n)) @ Q.T
        b = rng.normal(size=n)
        x, work = b.copy(), A.copy()
        assert spd_solve_in_place(work, x)
        np.testing.assert_allclose(A @ x, b, rtol=0, atol=1e-14 * cond * np.abs(b).max())
        np.testing.assert_allclose(x, np.linalg.solve(A, b), rtol=1e-15 * cond * 10)


def test_a_matrix_that_is_not_positive_definite_gives_nan_and_false():
    for A in (
        np.diag([1.0, -1.0, 2.0]),
        np.zeros((3, 3)),
        np.diag([1.0, np.nan, 1.0]),
        np.diag([1.0, np.inf, 1.0]),
    ):
        x = np.ones(3)
        assert not spd_solve_in_place(A.copy(), x)
        assert np.isnan(x).all()


def test_a_specialized_entry_point_computes_what_the_dispatcher_does(rng):
    A = np.eye(6) * 2.0 + 0.1
    b = rng.normal(size=6)
    via_dispatch, via_entry = b.copy(), b.copy()
    spd_solve_in_place(A.copy(), via_dispatch)
    entry = specialized(spd_solve_in_place, A.copy(), via_entry)
    assert (entry is spd_solve_in_place) == bool(numba.config.DISABLE_JIT)
    entry(A.copy(), via_entry)
    np.testing.assert_array_equal(via_entry, via_dispatch)
