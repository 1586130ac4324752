import numpy as np
import pytest

from tests.core.conftest import random_pose
from wdpr.attitude import omega_to_rate, pose_rate_map, rate_to_omega, rotation_matrix
from wdpr.errors import ForwardKinematicsError
from wdpr.forward_kinematics import forward_kinematics
from wdpr.kinematics import (
    pose_jacobian,
    pose_jacobian_dot,
    structure_matrix,
    wire_lengths,
    wire_vectors,
)
from wdpr.kinematics_batch import wire_length_rates


def test_rotation_is_orthonormal_with_unit_determinant(rng):
    for _ in range(20):
        R = rotation_matrix(*rng.uniform(-1.0, 1.0, 3))
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-14)
        assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-14)


def test_angular_velocity_map_matches_derivative_of_rotation(rng):
    """[omega]x = R' R^T with omega = H(X) X'_attitude."""
    h = 1e-6
    for _ in range(10):
        att, rate = rng.uniform(-0.6, 0.6, 3), rng.uniform(-1.0, 1.0, 3)
        dR = (rotation_matrix(*(att + h * rate)) - rotation_matrix(*(att - h * rate))) / (2 * h)
        W = dR @ rotation_matrix(*att).T
        omega_fd = np.array([W[2, 1], W[0, 2], W[1, 0]])
        omega = rate_to_omega(att[1], att[2]) @ rate
        np.testing.assert_allclose(omega, omega_fd, atol=1e-8)
        back = np.empty(3)
        omega_to_rate(att[1], att[2], omega, back)
        np.testing.assert_allclose(back, rate, atol=1e-12)


def test_jacobian_matches_finite_differences_of_wire_lengths(model, rng):
    B, P = model.frame_points_m, model.platform_points_m
    h = 1e-6
    for _ in range(10):
        X = random_pose(rng)
        J = pose_jacobian(B, P, X)
        J_fd = np.column_stack(
            [
                (wire_lengths(B, P, X + h * e) - wire_lengths(B, P, X - h * e)) / (2 * h)
                for e in np.eye(6)
            ]
        )
        np.testing.assert_allclose(J, J_fd, atol=1e-8)


def test_wire_length_rates_of_many_samples_are_each_samples_jacobian_times_its_rate(model, rng):
    B, P = model.frame_points_m, model.platform_points_m
    poses = np.array([random_pose(rng) for _ in range(25)])
    rates = rng.uniform(-1.0, 1.0, (25, 6))
    expected = np.array([pose_jacobian(B, P, X) @ dX for X, dX in zip(poses, rates, strict=True)])
    np.testing.assert_allclose(wire_length_rates(B, P, poses, rates), expected, rtol=0, atol=1e-14)


def test_jacobian_time_derivative_matches_finite_differences(model, rng):
    B, P = model.frame_points_m, model.platform_points_m
    h = 1e-6
    for _ in range(10):
        X, dX = random_pose(rng), rng.uniform(-1.0, 1.0, 6)
        Jd_fd = (pose_jacobian(B, P, X + h * dX) - pose_jacobian(B, P, X - h * dX)) / (2 * h)
        np.testing.assert_allclose(pose_jacobian_dot(B, P, X, dX), Jd_fd, atol=1e-7)


def test_structure_matrix_is_minus_transposed_twist_jacobian_and_gives_wire_wrench(model, rng):
    """Virtual work: T . L' = -(S T) . twist for every twist."""
    B, P = model.frame_points_m, model.platform_points_m
    X = random_pose(rng)
    S = structure_matrix(B, P, X)
    J = pose_jacobian(B, P, X)
    T, dX = rng.uniform(5.0, 50.0, 8), rng.uniform(-1.0, 1.0, 6)
    twist = pose_rate_map(X) @ dX
    assert T @ (J @ dX) == pytest.approx(-(S @ T) @ twist, rel=1e-12)
    _, u, _ = wire_vectors(B, P, X)
    np.testing.assert_allclose(S[:3], u.T, atol=1e-15)


def test_forward_kinematics_recovers_pose_from_its_wire_lengths(model, rng):
    B, P = model.frame_points_m, model.platform_points_m
    for _ in range(20):
        X = random_pose(rng)
        guess = X + rng.uniform(-0.02, 0.02, 6)
        X_fk, residual = forward_kinematics(B, P, wire_lengths(B, P, X), guess)
        np.testing.assert_allclose(X_fk, X, atol=1e-10)
        assert residual < 1e-12


def test_forward_kinematics_rejects_lengths_no_pose_can_have(model):
    B, P = model.frame_points_m, model.platform_points_m
    X = np.array([0.0, 0.0, -0.582, 0.0, 0.0, 0.0])
    lengths = wire_lengths(B, P, X)
    lengths[0] += 0.05  # one wire 5 cm too long: inconsistent with the other seven
    with pytest.raises(ForwardKinematicsError, match="inconsistent"):
        forward_kinematics(B, P, lengths, X)
    with pytest.raises(ForwardKinematicsError, match="positive finite"):
        forward_kinematics(B, P, np.full(8, np.nan), X)
