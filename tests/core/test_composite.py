"""The measured uncertainty zeta, the composite law (wdpr.uncertainty) and normalised RBF inputs,
on the rigid plant through the core (no FMI), with the default scenario's nominal model and
adaptation and the disturbance of eq. (34) in N and N.m (the default's moments are 10 times
smaller: this is the harder case)."""

import numpy as np
import pytest

from wdpr.closed_loop import run_closed_loop
from wdpr.controller import N_INPUTS, make_gains, rbf_activation, rbf_centres
from wdpr.controller_options import PAPER_KD, PAPER_KP
from wdpr.disturbance import paper_disturbance
from wdpr.equilibrium import set_initial_rate, static_equilibrium
from wdpr.geometry import load_geometry
from wdpr.model import build_model
from wdpr.params import with_overrides
from wdpr.plant import Plant
from wdpr.trajectories import NOMINAL_POSE, SineTrajectory, paper_6dof

STEP_S = 5e-4
HOLD = SineTrajectory("hold", NOMINAL_POSE.copy(), np.zeros(6))
# scenarios/paper-6dof.toml
MISMATCH = {
    "end_effector.mass_kg": 1.2,
    "end_effector.inertia_xx_kg_m2": 0.008,
    "end_effector.inertia_yy_kg_m2": 0.04,
    "end_effector.inertia_zz_kg_m2": 0.048,
    "drive.motor_inertia_kg_m2": 3.9e-5,
}


@pytest.fixture(scope="module")
def feasible(params):
    return build_model(load_geometry("feasible"), params)


@pytest.fixture(scope="module")
def wrong(params):
    return build_model(load_geometry("feasible"), with_overrides(params, MISMATCH))


def default_gains(mode, **kw):
    """The default scenario's controller (paper-6dof.toml)."""
    settings = {
        "gamma": 300.0,
        "q_rate_weight": 10.0,
        "rbf_inputs": "normalised",
        "gamma_composite": 1000.0,
        "filter_rate_per_s": 2000.0,
        "widths": np.full(5, 3.0),
        "compensate_gravity": False,
    }
    settings.update(kw)
    widths, gamma = settings.pop("widths"), settings.pop("gamma")
    return make_gains(
        PAPER_KP,
        PAPER_KD,
        50.0,
        2e-3,
        2e-2,
        widths,
        gamma,
        0.0,
        0.64,
        mode,
        "bounded",
        5.0,
        500.0,
        **settings,
    )


def six_dof_run(model, nominal, gains, duration_s):
    trajectory = paper_6dof()
    eq = static_equilibrium(model, trajectory.centre, True, 5.0, 500.0)
    y0 = eq.y0.copy()
    set_initial_rate(y0, model, True, trajectory.evaluate(0.0)[1])
    plant = Plant(model, y0, eq.rest0_m, True, 2.5e-4)
    return run_closed_loop(
        plant,
        gains,
        nominal,
        trajectory,
        STEP_S,
        duration_s,
        disturbance=lambda e, de: paper_disturbance(e, de, 1.5, 9.81),
    )


def band_entry_s(log) -> np.ndarray:
    """Per axis, the time from which |z_hat - zeta| / max |zeta| (from 0.5 s) stays within 0.025."""
    ok = np.all(np.isfinite(log.zeta), axis=1)
    t, rel = (
        log.t_s[ok],
        (log.z_hat[ok] - log.zeta[ok]) / np.max(np.abs(log.zeta[ok][log.t_s[ok] >= 0.5]), axis=0),
    )
    entry = np.full(6, np.inf)
    for k in range(6):
        outside = np.flatnonzero(np.abs(rel[:, k]) > 0.025)
        entry[k] = (
            t[0]
            if not outside.size
            else (t[outside[-1] + 1] if outside[-1] + 1 < len(t) else np.inf)
        )
    return entry


def test_measured_uncertainty_is_zero_for_an_exact_model_and_the_wrench_for_a_known_one(feasible):
    """zeta = D + dA X'' + dB X' + dC: nothing with an exact model, -mu w_ext for a constant wrench
    at the level pose (D = -mu G^T w, G = I there)."""
    gains = default_gains("pd", compensate_gravity=True)
    eq = static_equilibrium(feasible, NOMINAL_POSE, True, 5.0, 500.0)
    quiet = run_closed_loop(
        Plant(feasible, eq.y0, eq.rest0_m, True, 2.5e-4), gains, feasible, HOLD, STEP_S, 0.2
    )
    assert np.nanmax(np.abs(quiet.zeta)) < 1e-9
    wrench = np.array([0.5, -0.3, 1.0, 0.02, -0.01, 0.01])
    pushed = run_closed_loop(
        Plant(feasible, eq.y0, eq.rest0_m, True, 2.5e-4),
        gains,
        feasible,
        HOLD,
        STEP_S,
        0.5,
        disturbance=lambda e, de: wrench,
    )
    expected = -feasible.mu_m_per_rad * wrench
    np.testing.assert_allclose(
        pushed.zeta[-2], expected, rtol=0.02, atol=1e-3 * np.abs(expected).max()
    )


def test_composite_law_enters_the_band_within_50_ms_where_the_paper_law_takes_hundreds(
    feasible, wrong
):
    entries = {
        mode: band_entry_s(six_dof_run(feasible, wrong, default_gains(mode), 1.5))
        for mode in ("rbf_pd", "rbf_pd_composite")
    }
    assert np.all(entries["rbf_pd_composite"] <= 0.05), entries
    # learns, but slowly
    assert np.all(entries["rbf_pd"] > 0.2) and np.all(np.isfinite(entries["rbf_pd"])), entries


def test_composite_law_is_stable_below_two_over_the_step_and_diverges_above(feasible, wrong):
    """The docstring's limit: gamma_c h |F[Theta]|^2 / |Theta(0)|^2 < 2, i.e. gamma_c < 4000 1/s at 0.5 ms."""
    limit = 2.0 / STEP_S
    below = six_dof_run(
        feasible, wrong, default_gains("rbf_pd_composite", gamma_composite=0.5 * limit), 1.0
    )
    above = six_dof_run(
        feasible, wrong, default_gains("rbf_pd_composite", gamma_composite=1.5 * limit), 1.0
    )
    assert np.all(np.isfinite(below.X)) and np.max(np.abs(below.X - below.Xd)[:, 3:]) < 1e-3
    assert not np.max(np.abs(above.X - above.Xd)) < 1e-2  # diverged (NaN once the state blew up)


def test_normalised_rbf_inputs_keep_every_node_answering_far_outside_the_centres():
    widths = np.full(5, 3.0)
    centres = rbf_centres(2e-3, 2e-2, normalised=True)
    theta0 = rbf_activation(np.zeros(N_INPUTS), centres, widths)
    rng = np.random.default_rng(3)
    for _ in range(200):
        x = np.tanh(rng.normal(scale=rng.choice([0.1, 1.0, 100.0]), size=N_INPUTS))
        ratio = (
            rbf_activation(x, centres, widths)
            @ rbf_activation(x, centres, widths)
            / (theta0 @ theta0)
        )
        assert 0.25 <= ratio <= 1.0 + 1e-12  # [0.26, 1] (wdpr.controller)
        assert rbf_activation(x, centres, widths)[2] >= np.exp(-12 / 18) - 1e-12  # the centre node
    raw = rbf_activation(
        np.r_[np.full(6, 0.05), np.full(6, 0.5)], rbf_centres(2e-3, 2e-2), np.full(5, 0.05)
    )
    assert np.all(raw < 1e-10)  # 25 centre spacings out, raw nodes are flat


def test_compensation_follows_errors_far_beyond_the_centres_only_with_normalised_inputs(feasible):
    """Soft PD (Kp / 100, Kd / 10) under a constant wrench: errors of tens of mm and mrad, far
    outside +/-2 mm, +/-20 mm/s. Raw nodes go flat and z_hat collapses; normalised ones follow."""
    wrench = np.array([5.0, -3.0, 8.0, 0.2, -0.1, 0.1])
    results = {}
    for inputs, width in (("raw", 0.05), ("normalised", 3.0)):
        gains = make_gains(
            PAPER_KP * 0.01,
            PAPER_KD * 0.1,
            50.0,
            2e-3,
            2e-2,
            np.full(5, width),
            20.0,
            0.0,
            100.0,
            "rbf_pd",
            "pseudo_inverse",
            5.0,
            500.0,
            rbf_inputs=inputs,
        )
        eq = static_equilibrium(feasible, NOMINAL_POSE, True, 5.0, 500.0)
        log = run_closed_loop(
            Plant(feasible, eq.y0, eq.rest0_m, True, 2.5e-4),
            gains,
            feasible,
            HOLD,
            STEP_S,
            3.0,
            disturbance=lambda e, de: wrench,
        )
        results[inputs] = log
    for log in results.values():  # both left the centres' range
        assert np.max(np.abs(log.X - log.Xd)[:, 3:]) > 10 * 2e-3
    raw, norm = results["raw"], results["normalised"]
    assert np.max(np.abs(raw.z_hat[-2])) < 1e-6 * np.max(np.abs(raw.zeta[-2]))  # collapsed
    rel = (norm.z_hat[-2] - norm.zeta[-2]) / np.abs(norm.zeta[-2])
    assert np.all(np.abs(rel) < 0.3), rel  # follows on every axis (the paper's slow law, 3 s in)
    assert np.max(np.abs(norm.X[-1] - norm.Xd[-1])[3:]) < 0.1 * np.max(
        np.abs(raw.X[-1] - raw.Xd[-1])[3:]
    )
