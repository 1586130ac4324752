import numpy as np
import pytest

from tests.core.conftest import random_pose
from wdpr.dynamics_elastic import elastic_energy_J, elastic_rhs
from wdpr.dynamics_rigid import rigid_rhs
from wdpr.equilibrium import static_equilibrium
from wdpr.errors import InfeasibleTensionError
from wdpr.geometry import load_geometry
from wdpr.kinematics import wire_lengths
from wdpr.model import build_model
from wdpr.nominal import nominal_model
from wdpr.plant import Plant

NOMINAL = np.array([0.0, 0.0, -0.582, 0.0, 0.0, 0.0])


@pytest.fixture(scope="module")
def feasible_model(params):
    return build_model(load_geometry("feasible"), params)


def rhs_of(model, y, tau, rest0, rigid, w_ext=None):
    dy, T = np.zeros_like(y), np.zeros(8)
    fn = rigid_rhs if rigid else elastic_rhs
    fn(
        y,
        tau,
        np.zeros(6) if w_ext is None else w_ext,
        model,
        rest0,
        dy,
        T,
        np.zeros(6),
        np.zeros((3, 3)),
    )
    return dy, T


@pytest.mark.parametrize("rigid", [False, True])
def test_platform_stays_at_rest_in_static_equilibrium(feasible_model, params, rigid):
    eq = static_equilibrium(
        feasible_model, NOMINAL, rigid, params.wire.tension_min_N, params.wire.tension_max_N
    )
    dy, T = rhs_of(feasible_model, eq.y0, eq.tau0_N_m, eq.rest0_m, rigid)
    np.testing.assert_allclose(dy, 0.0, atol=1e-9)
    np.testing.assert_allclose(T, eq.tension0_N, rtol=1e-9)
    plant = Plant(feasible_model, eq.y0, eq.rest0_m, rigid, params.integration.elastic_substep_s)
    for _ in range(200):
        plant.step(1e-3, eq.tau0_N_m, np.zeros(6))
    np.testing.assert_allclose(plant.pose, NOMINAL, atol=1e-9)
    np.testing.assert_allclose(plant.tension_N, eq.tension0_N, rtol=1e-6)


def test_elastic_equilibrium_is_refused_where_no_positive_tensions_hold_the_platform(model, params):
    with pytest.raises(InfeasibleTensionError) as info:
        static_equilibrium(
            load_model := build_model(load_geometry("table1"), params),
            NOMINAL,
            False,
            params.wire.tension_min_N,
            params.wire.tension_max_N,
        )
    assert info.value.margin_N < 0
    assert "no static equilibrium" in str(info.value)
    rigid = static_equilibrium(load_model, NOMINAL, True, 5.0, 500.0)
    assert rigid.negative_wires > 0  # the paper's pseudo-inverse needs wires that push


def test_slack_wire_has_zero_tension_and_leaves_its_motor_unloaded(feasible_model, params):
    eq = static_equilibrium(feasible_model, NOMINAL, False, 5.0, 500.0)
    rest0 = eq.rest0_m.copy()
    rest0[2] = (
        wire_lengths(feasible_model.frame_points_m, feasible_model.platform_points_m, NOMINAL)[2]
        + 1e-6
    )
    y = eq.y0.copy()
    y[6:9] = [0.0, 0.0, 0.05]  # rising, which lengthens wire 3: its damper alone would pull (2.5 N)
    dy, T = rhs_of(feasible_model, y, eq.tau0_N_m, rest0, False)
    assert T[2] == 0.0
    assert dy[12 + 8 + 2] == pytest.approx(eq.tau0_N_m[2] / feasible_model.motor_inertia_kg_m2[2])
    assert np.all(np.delete(T, 2) > 0.0)


def test_energy_balance_holds_with_damping_off(feasible_model, params):
    """E(t) - E(0) = work of the (constant) torques + strain energy reeled through the drives."""
    model = feasible_model._replace(
        wire_damping_N_s_per_m=0.0, motor_damping_N_m_s_per_rad=np.zeros(8)
    )
    eq = static_equilibrium(model, NOMINAL, False, 5.0, 500.0)
    y0 = eq.y0.copy()
    y0[6:12] = [0.05, -0.03, 0.02, 0.3, -0.2, 0.1]  # kick: 15 mJ of kinetic energy
    plant = Plant(model, y0, eq.rest0_m, False, 2e-5)
    mu, EA = model.mu_m_per_rad, model.wire_EA_N

    def flux_W(y):
        lengths = wire_lengths(model.frame_points_m, model.platform_points_m, y[:6])
        rest = plant.rest0_m - mu * y[12:20]
        s = np.maximum(lengths - rest, 0.0)
        return np.sum(0.5 * EA / rest**2 * s**2 * mu * y[20:28])

    E0 = elastic_energy_J(plant.y, model, plant.rest0_m)
    theta0 = plant.y[12:20].copy()
    flux_J, prev = 0.0, flux_W(plant.y)
    dt = 1e-4
    worst = 0.0
    for _ in range(3000):
        plant.step(dt, eq.tau0_N_m, np.zeros(6))
        now = flux_W(plant.y)
        flux_J += 0.5 * (prev + now) * dt
        prev = now
        work_J = eq.tau0_N_m @ (plant.y[12:20] - theta0)
        balance = elastic_energy_J(plant.y, model, plant.rest0_m) - E0 - work_J - flux_J
        worst = max(worst, abs(balance))
    kick_J = E0 - elastic_energy_J(eq.y0, model, eq.rest0_m)
    assert kick_J > 2e-3
    assert worst < 1e-5 * kick_J  # drift bound: 10 ppm of the kick's energy over 0.3 s


def test_elastic_wires_converge_to_rigid_as_stiffness_grows(feasible_model):
    """Same holding torques plus a small torque wave (no wire goes slack): error ~ 1 / EA."""
    tau0 = static_equilibrium(feasible_model, NOMINAL, False, 20.0, 500.0).tau0_N_m
    bump = 0.003 * np.array([1, -1, 1, -1, 1, 1, -1, 1.0])

    def run(rigid, EA):
        model = feasible_model._replace(
            wire_EA_N=EA, wire_damping_N_s_per_m=0.02 * np.sqrt(EA * 1.5)
        )
        eq = static_equilibrium(model, NOMINAL, rigid, 20.0, 500.0)
        plant = Plant(model, eq.y0, eq.rest0_m, rigid, 2e-4 * np.sqrt(1e5 / EA))
        for k in range(300):
            plant.step(1e-3, tau0 + bump * np.sin(2 * np.pi * 3 * k * 1e-3), np.zeros(6))
            assert rigid or plant.n_slack_or_negative() == 0
        return plant.pose

    rigid = run(True, 1e5)
    assert np.max(np.abs(rigid - NOMINAL)) > 1e-2  # the wave really moves the platform
    errors = [np.max(np.abs(run(False, EA) - rigid)) for EA in (1e5, 1e6, 1e7)]
    assert 5.0 < errors[0] / errors[1] < 20.0
    assert 5.0 < errors[1] / errors[2] < 20.0
    assert errors[2] < 2e-6


def test_nominal_model_with_true_parameters_reproduces_the_rigid_plant(feasible_model, rng):
    """Oracle: A X'' + B X' + C = J^T tau + D_g, with X'' from the rigid right-hand side."""
    from wdpr.attitude import pose_rate_map, rate_to_omega_dot
    from wdpr.kinematics import pose_jacobian

    rest0 = np.full(8, 0.8)
    for _ in range(5):
        X, dX, tau = random_pose(rng), rng.uniform(-0.5, 0.5, 6), rng.uniform(-0.1, 0.3, 8)
        y = np.zeros(12)
        y[:6] = X
        y[6:12] = pose_rate_map(X) @ dX
        dy, _ = rhs_of(feasible_model, y, tau, rest0, True)
        Gd = np.zeros((6, 6))
        Gd[3:, 3:] = rate_to_omega_dot(X[4], X[5], dX[4], dX[5])
        ddX = np.linalg.solve(pose_rate_map(X), dy[6:12] - Gd @ dX)
        A, B, C, D_g = nominal_model(X, dX, feasible_model)
        J = pose_jacobian(feasible_model.frame_points_m, feasible_model.platform_points_m, X)
        np.testing.assert_allclose(A @ ddX + B @ dX + C, J.T @ tau + D_g, atol=1e-10)
        assert np.all(np.linalg.eigvalsh(-(A + A.T) / 2) > 0)  # -A/mu = M_X is positive definite
