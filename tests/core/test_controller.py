import numpy as np
import pytest
from scipy.linalg import expm

from wdpr.attitude import pose_rate_map
from wdpr.closed_loop import run_closed_loop
from wdpr.controller import (
    adapt_weights,
    control_step,
    error_dynamics,
    lyapunov_matrix,
    lyapunov_weights,
    make_gains,
    max_stable_step_s,
    rbf_activation,
)
from wdpr.controller_options import PAPER_KD, PAPER_KP
from wdpr.equilibrium import static_equilibrium
from wdpr.geometry import load_geometry
from wdpr.model import build_model
from wdpr.plant import Plant
from wdpr.trajectories import NOMINAL_POSE, SineTrajectory, paper_6dof, prototype_1dof
from wdpr.uncertainty import new_memory

HOLD = SineTrajectory("hold", NOMINAL_POSE.copy(), np.zeros(6))
WRENCH = np.array([0.5, -0.3, 1.0, 0.02, -0.01, 0.01])  # N and N.m, unknown to the controller


@pytest.fixture(scope="module")
def feasible(params):
    return build_model(load_geometry("feasible"), params)


def gains(
    mode="rbf_pd", handling="pseudo_inverse", gamma=20.0, limit=100.0, t_min=5.0, t_max=500.0, **kw
):
    return make_gains(
        PAPER_KP,
        PAPER_KD,
        50.0,
        2e-3,
        2e-2,
        np.full(5, 0.05),
        gamma,
        0.0,
        limit,
        mode,
        handling,
        t_min,
        t_max,
        **kw,
    )


def rigid_plant(model, offset=None):
    eq = static_equilibrium(model, NOMINAL_POSE, True, 5.0, 500.0)
    plant = Plant(model, eq.y0, eq.rest0_m, True, 1e-3)
    if offset is not None:
        plant.y[:6] += offset
    return plant


def test_lyapunov_matrix_solves_the_lyapunov_equation_and_is_positive_definite():
    P = lyapunov_matrix(PAPER_KP, PAPER_KD, 50.0)
    K1 = error_dynamics(PAPER_KP, PAPER_KD)
    Q = lyapunov_weights(PAPER_KP, 50.0, 1.0)
    residual = P @ K1 + K1.T @ P + Q
    assert np.max(np.abs(residual)) < 1e-9 * np.max(np.abs(Q))
    assert np.all(np.linalg.eigvalsh(P) > 0)


def test_tracking_error_decays_as_the_pd_error_equation_predicts(feasible):
    """Perfect nominal model, no disturbance: e'' + Kd e' + Kp e = 0, axis by axis."""
    e0 = np.array([2e-3, -1e-3, 1e-3, 0.01, -0.01, 0.02])
    dt = 1e-4
    log = run_closed_loop(rigid_plant(feasible, e0), gains("pd"), feasible, HOLD, dt, 1.0)
    predicted = np.array(
        [
            [
                (expm(np.array([[0, 1], [-kp, -kd]]) * t) @ [e, 0.0])[0]
                for e, kp, kd in zip(e0, PAPER_KP, PAPER_KD, strict=True)
            ]
            for t in log.t_s
        ]
    )
    measured = log.X - NOMINAL_POSE
    # within 1 % of e0
    assert np.max(np.abs(measured - predicted) / np.abs(e0), axis=0).max() < 0.01
    assert np.all(np.abs(measured[-1]) < 0.05 * np.abs(e0))  # and it really decayed


@pytest.mark.parametrize("trajectory", [HOLD, prototype_1dof()], ids=lambda t: t.name)
def test_network_learns_a_constant_unknown_wrench_and_beats_pd(feasible, trajectory):
    errors = {}
    for mode in ("pd", "rbf_pd"):
        log = run_closed_loop(
            rigid_plant(feasible),
            gains(mode),
            feasible,
            trajectory,
            5e-4,
            4.0,
            disturbance=lambda e, de: WRENCH,
        )
        errors[mode] = np.abs(log.X - log.Xd)[-2000:].max(axis=0)  # the last second
        zeta = -feasible.mu_m_per_rad * pose_rate_map(log.X[-1]).T @ WRENCH  # D of eq. (4)
    np.testing.assert_allclose(log.z_hat[-1], zeta, rtol=0.05)
    assert np.all(errors["rbf_pd"] < 0.2 * errors["pd"]), errors


def test_lyapunov_function_does_not_grow_along_a_run():
    """Error dynamics x' = K1 x + K2 (Xi*^T Theta - Xi_hat^T Theta), sampled as the controller is:
    V = x^T P x + tr(Xi~ G^-1 Xi~^T) must not grow (up to the sampling's O(h^2))."""
    rng = np.random.default_rng(5)
    g = gains()
    K1 = error_dynamics(PAPER_KP, PAPER_KD)
    dt = 2e-5
    step = expm(K1 * dt)
    # exact ZOH response to a held acceleration
    forced = np.linalg.solve(K1, step - np.eye(12))[:, 6:]
    xi_star = rng.normal(0, 0.05, (5, 6))
    xi = np.zeros((5, 6))
    x = np.r_[rng.normal(0, 1e-3, 6), rng.normal(0, 1e-2, 6)]
    G_inv = np.linalg.inv(g.G)

    def V(x, xi):
        d = xi_star - xi
        return x @ g.P @ x + np.trace(d @ G_inv @ d.T)

    values = [V(x, xi)]
    for _ in range(20000):
        theta = rbf_activation(x, g.centres, g.widths)
        push = (xi_star - xi).T @ theta
        adapt_weights(xi, theta, x, g.P, g.G, 0.0, g.x_scale, dt)
        x = step @ x + forced @ push
        values.append(V(x, xi))
    values = np.array(values)
    assert np.max(np.diff(values) / values[:-1]) < 1e-3
    assert values[-1] < 0.5 * values[0]


def test_bounded_tensions_respect_their_bounds_and_infeasibility_is_reported(feasible):
    tau, T, z, e = np.zeros(8), np.zeros(8), np.zeros(6), np.zeros(6)
    Xd, dXd, ddXd = paper_6dof().evaluate(1.0)
    xi = np.zeros((5, 6))
    _, ok, margin, _, _ = control_step(
        Xd,
        dXd,
        ddXd,
        Xd,
        dXd,
        np.zeros(8),
        xi,
        new_memory(),
        gains(handling="bounded"),
        feasible,
        5e-4,
        tau,
        T,
        z,
        e,
        np.zeros(6),
    )
    assert ok and margin >= 0
    assert np.all(T >= 5.0 - 1e-6) and np.all(T <= 500.0 + 1e-6)
    tau_pinv, T_pinv = np.zeros(8), np.zeros(8)
    control_step(
        Xd,
        dXd,
        ddXd,
        Xd,
        dXd,
        np.zeros(8),
        xi,
        new_memory(),
        gains(),
        feasible,
        5e-4,
        tau_pinv,
        T_pinv,
        z,
        e,
        np.zeros(6),
    )
    from wdpr.kinematics import pose_jacobian

    JT = pose_jacobian(feasible.frame_points_m, feasible.platform_points_m, Xd).T
    np.testing.assert_allclose(JT @ tau, JT @ tau_pinv, atol=1e-10)  # same wrench, other tensions
    _sat, ok, margin, _, _ = control_step(
        Xd,
        dXd,
        ddXd,
        Xd,
        dXd,
        np.zeros(8),
        xi,
        new_memory(),
        gains(handling="bounded", t_min=200.0, t_max=201.0),
        feasible,
        5e-4,
        tau,
        T,
        z,
        e,
        np.zeros(6),
    )
    assert not ok and margin < 0


def test_torque_saturation_is_clipped_and_reported(feasible):
    tau, T, z, e = np.zeros(8), np.zeros(8), np.zeros(6), np.zeros(6)
    Xd, dXd, ddXd = paper_6dof().evaluate(0.0)
    sat, _, _, _, _ = control_step(
        Xd,
        dXd,
        ddXd,
        Xd + 0.05,
        dXd,
        np.zeros(8),
        np.zeros((5, 6)),
        new_memory(),
        gains(limit=0.02),
        feasible,
        5e-4,
        tau,
        T,
        z,
        e,
        np.zeros(6),
    )
    assert sat and np.max(np.abs(tau)) == pytest.approx(0.02)


def test_largest_stable_step_for_eq33_gains_matches_the_closed_loop(feasible):
    h_max = max_stable_step_s(PAPER_KP, PAPER_KD)
    assert h_max == pytest.approx(0.952e-3, abs=2e-6)  # 2 / (Kd_z + Kp_z h / 2): just under 1 ms
    offset = np.array([2e-3, 0, 0, 0, 0, 0])
    stable = run_closed_loop(
        rigid_plant(feasible, offset), gains("pd"), feasible, HOLD, 0.97 * h_max, 1.0
    )
    unstable = run_closed_loop(
        rigid_plant(feasible, offset), gains("pd"), feasible, HOLD, 1.03 * h_max, 1.0
    )
    assert np.max(np.abs(stable.X[-1] - NOMINAL_POSE)) < 1e-8
    assert np.max(np.abs(unstable.X[-1] - NOMINAL_POSE)) > 1e-2


def test_motor_speed_damping_holds_the_elastic_plant_that_the_paper_law_cannot(feasible, params):
    """The rigid-wire law alone diverges on elastic wires; collocated motor damping fixes it."""
    results = {}
    for kv in (0.0, 0.1):
        eq = static_equilibrium(feasible, NOMINAL_POSE, False, 5.0, 500.0)
        plant = Plant(feasible, eq.y0, eq.rest0_m, False, params.integration.elastic_substep_s)
        plant.y[0] += 2e-3
        log = run_closed_loop(
            plant, gains("pd", "bounded", motor_damping_N_m_s_per_rad=kv), feasible, HOLD, 2e-4, 1.0
        )
        results[kv] = float(np.max(np.abs(log.X[-1] - NOMINAL_POSE)))
    assert not results[0.0] < 2e-3  # diverged (NaN once the state blew up) or left the workspace
    assert results[0.1] < 2e-4  # 2 mm offset reduced tenfold within 1 s
