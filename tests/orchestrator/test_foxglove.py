"""The end effector's orientation in the 3D view: the quaternion of a rotation matrix."""

from __future__ import annotations

import numpy as np
import pytest

from orchestrator.log.foxglove import quaternion
from wdpr.attitude import rotation_matrix


def _matrix(q: dict) -> np.ndarray:
    x, y, z, w = q["x"], q["y"], q["z"], q["w"]
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


# each branch of Shepperd's method: the trace, then each diagonal element, the largest
@pytest.mark.parametrize(
    "angles", [(0.1, -0.2, 0.3), (3.0, 0.1, 0.05), (0.05, 3.0, 0.1), (0.1, 0.05, 3.0)]
)
def test_the_quaternion_is_a_unit_one_that_rotates_as_the_matrix_does(angles):
    R = rotation_matrix(*angles)
    q = quaternion(R)
    assert np.linalg.norm(list(q.values())) == pytest.approx(1.0, abs=1e-14)
    np.testing.assert_allclose(_matrix(q), R, atol=1e-14)


def test_the_quaternions_of_random_rotations_give_their_matrices_back():
    for angles in np.random.default_rng(11).uniform(-np.pi, np.pi, (200, 3)):
        R = rotation_matrix(*angles)
        np.testing.assert_allclose(_matrix(quaternion(R)), R, atol=1e-13)
