import numpy as np
import pytest

from wdpr.disturbance import paper_disturbance
from wdpr.errors import ParameterError
from wdpr.trajectories import paper_6dof, prototype_1dof, trajectory_by_name


@pytest.mark.parametrize("trajectory", [paper_6dof(), prototype_1dof()], ids=lambda t: t.name)
def test_trajectory_derivatives_match_finite_differences(trajectory):
    t = np.linspace(0.0, 7.0, 50)
    h = 1e-5
    _X, dX, ddX = trajectory.evaluate(t)
    np.testing.assert_allclose(
        dX, (trajectory.evaluate(t + h)[0] - trajectory.evaluate(t - h)[0]) / (2 * h), atol=1e-9
    )
    np.testing.assert_allclose(
        ddX, (trajectory.evaluate(t + h)[1] - trajectory.evaluate(t - h)[1]) / (2 * h), atol=1e-9
    )


def test_a_sampled_loop_sees_what_evaluate_gives():
    trajectory = paper_6dof()
    out = np.zeros(18)
    sample = trajectory.sampler(out)
    for t in (0.0, 0.3, 7.25):
        sample(t)
        np.testing.assert_array_equal(out, np.concatenate(trajectory.evaluate(t)))


def test_paper_trajectory_reads_eq36_as_errata_states():
    X, _, _ = paper_6dof().evaluate(np.pi / 2)
    np.testing.assert_allclose(X, [0.2, 0.2, 0.2 - 0.582, np.pi / 6, np.pi / 6, np.pi / 6])
    X1, _, _ = prototype_1dof().evaluate(np.pi / 2)
    np.testing.assert_allclose(X1, [0.2, 0, -0.582, 0, 0, 0])
    with pytest.raises(ParameterError, match="trajectory 'circle' is unknown"):
        trajectory_by_name("circle")


def test_disturbance_grows_with_error_norms_as_eq34_states():
    e, de = np.array([3.0, 4.0, 0, 0, 0, 0]), np.array([0, 0, 0, 0, 0, 2.0])
    np.testing.assert_allclose(paper_disturbance(e, de, 1.5, 9.81), np.full(6, 1 + 2 * 5 + 3 * 2))
    with_weight = paper_disturbance(e, de, 1.5, 9.81, include_weight=True)
    assert with_weight[2] == pytest.approx(17 + 1.5 * 9.81)


def test_each_trajectory_takes_only_the_amplitudes_it_has():
    from wdpr.trajectories import amplitudes_taken

    given = {"translation_amplitude_m": 0.1, "attitude_amplitude_rad": 0.2, "trajectory": "x"}
    assert amplitudes_taken("paper-6dof", given) == {
        "translation_amplitude_m": 0.1,
        "attitude_amplitude_rad": 0.2,
    }
    assert amplitudes_taken("prototype-1dof", given) == {"translation_amplitude_m": 0.1}
