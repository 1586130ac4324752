import numpy as np

from wdpr.equilibrium import static_equilibrium
from wdpr.geometry import load_geometry
from wdpr.model import build_model
from wdpr.plant import Plant

NOMINAL = np.array([0.0, 0.0, -0.582, 0.0, 0.0, 0.0])


def _run(model, eq, substep, windows, dts=None, modulated=True, kick=1.0):
    plant = Plant(model, eq.y0, eq.rest0_m, False, substep)
    y0 = plant.y.copy()
    y0[6:12] = kick * np.array([0.01, 0.005, -0.01, 0.1, -0.05, 0.05])
    plant.y[:] = y0
    for k in range(windows):
        dt = 1e-3 if dts is None else dts[k]
        gain = 1 + 0.1 * np.sin(2 * np.pi * 5 * plant.time_s) if modulated else 1.1
        plant.step(dt, eq.tau0_N_m * gain, np.zeros(6))
    return plant


def test_chosen_elastic_substep_is_converged_and_rk4_shows_fourth_order(params):
    """20 N pretension, a kick and a torque wave; no wire goes slack, so the RHS is smooth."""
    model = build_model(load_geometry("feasible"), params)
    eq = static_equilibrium(model, NOMINAL, False, 20.0, 500.0)
    h = params.integration.elastic_substep_s
    reference = _run(model, eq, h / 32, 100)
    assert np.min(reference.tension_N) > 10.0
    err = [np.max(np.abs(_run(model, eq, s, 100).y[:6] - reference.y[:6])) for s in (h, h / 2)]
    assert err[0] < 1e-10  # chosen sub-step: pose error below 0.1 nm after 0.1 s
    assert err[0] / err[1] > 10.0  # halving the step cuts the error about 16 times (4th order)
    tension_error = np.max(np.abs(_run(model, eq, h, 100).tension_N - reference.tension_N))
    assert tension_error < 1e-6 * np.max(reference.tension_N)


def test_substep_stays_accurate_when_wires_go_slack(params):
    """5 N pretension and a larger kick make wires go slack: the kink limits RK4's order, but
    the pose error after 0.1 s stays below 0.1 um."""
    model = build_model(load_geometry("feasible"), params)
    eq = static_equilibrium(model, NOMINAL, False, 5.0, 500.0)
    h = params.integration.elastic_substep_s
    reference = _run(model, eq, h / 32, 100, kick=2.0)
    assert np.max(np.abs(_run(model, eq, h, 100, kick=2.0).y[:6] - reference.y[:6])) < 1e-7


def test_variable_communication_steps_match_fixed_steps_within_integrator_tolerance(params):
    model = build_model(load_geometry("feasible"), params)
    eq = static_equilibrium(model, NOMINAL, False, 5.0, 500.0)
    rng = np.random.default_rng(7)
    dts = rng.uniform(0.2e-3, 1.8e-3, 400)
    dts *= 0.1 / dts.sum()
    fixed = _run(model, eq, params.integration.elastic_substep_s, 100, modulated=False)
    variable = _run(model, eq, params.integration.elastic_substep_s, 400, dts, modulated=False)
    assert abs(variable.time_s - fixed.time_s) < 1e-12
    np.testing.assert_allclose(variable.y[:6], fixed.y[:6], atol=1e-8)  # integrator tolerance


def test_plant_state_round_trip_gives_bit_identical_future(params):
    model = build_model(load_geometry("feasible"), params)
    eq = static_equilibrium(model, NOMINAL, False, 5.0, 500.0)
    plant = _run(model, eq, params.integration.elastic_substep_s, 20)
    saved = plant.get_state()
    first = _run_more(plant, 30)
    plant.set_state(saved)
    second = _run_more(plant, 30)
    assert np.array_equal(first, second)


def _run_more(plant, n):
    out = []
    for k in range(n):
        plant.step(1e-3, np.full(8, 0.02 + 1e-3 * k), np.zeros(6))
        out.append(np.concatenate([plant.y, plant.tension_N]))
    return np.array(out)
