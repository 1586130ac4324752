"""The loops the co-simulation is measured against (benchmarks/bench_cosim.py): the same plant,
controller and disturbance as a shipped scenario stepped directly through the core, in one Python
loop (`wdpr.closed_loop.run_closed_loop`: "direct core") and in one numba loop with no Python per
step ("compiled core loop": the floor).
"""

from __future__ import annotations

import time

import numpy as np
from numba import njit

from wdpr.closed_loop import run_closed_loop
from wdpr.controller import control_step, make_gains
from wdpr.controller_options import PAPER_KD, PAPER_KP
from wdpr.disturbance import PAPER_COEFFICIENTS, disturbance_into, paper_disturbance
from wdpr.equilibrium import set_initial_rate, static_equilibrium
from wdpr.geometry import load_geometry
from wdpr.model import build_model
from wdpr.params import load_physical_params, with_overrides
from wdpr.plant import Plant, step_with_outputs
from wdpr.trajectories import paper_6dof
from wdpr.trajectory_kernels import sine_into
from wdpr.uncertainty import new_memory

# The direct loops' copies of the shipped scenarios' controllers (their parameters, by hand: the
# direct loops have no scenario reader), and each scenario's disturbance scales per axis.
ADAPTATION = {
    "gamma": 300.0,
    "q_rate_weight": 10.0,
    "rbf_inputs": "normalised",
    "compensate_gravity": False,
}
NOMINAL = {
    "end_effector.mass_kg": 1.2,
    "end_effector.inertia_xx_kg_m2": 0.008,
    "end_effector.inertia_yy_kg_m2": 0.04,
    "end_effector.inertia_zz_kg_m2": 0.048,
    "drive.motor_inertia_kg_m2": 3.9e-5,
}
SCENARIOS = {
    "paper-6dof": {
        "geometry": "feasible",
        "rigid": True,
        "handling": "bounded",
        "limit": 0.64,
        "kv": 0.0,
        "sigma": 0.0,
        "mode": "rbf_pd",
        "scales": np.ones(6),
    },
    "paper-6dof-honest": {
        "geometry": "feasible",
        "rigid": False,
        "handling": "bounded",
        "limit": 0.64,
        "kv": 0.1,
        "sigma": 10.0,
        "mode": "rbf_pd_composite",
        "scales": np.r_[np.ones(3), np.full(3, 0.1)],
    },
}


def _core(name: str):
    """The plant, controller gains and model of the scenario, for the direct loops."""
    cfg = SCENARIOS[name]
    params = load_physical_params()
    model = build_model(load_geometry(cfg["geometry"]), params)
    eq = static_equilibrium(model, paper_6dof().centre, cfg["rigid"], 5.0, 500.0)
    y0 = eq.y0.copy()
    set_initial_rate(y0, model, cfg["rigid"], paper_6dof().evaluate(0.0)[1])
    substep = (
        params.integration.rigid_substep_s if cfg["rigid"] else params.integration.elastic_substep_s
    )
    plant = Plant(model, y0, eq.rest0_m, cfg["rigid"], substep)
    adaptation = dict(ADAPTATION)
    gains = make_gains(
        PAPER_KP,
        PAPER_KD,
        50.0,
        2e-3,
        2e-2,
        np.full(5, 3.0),
        adaptation.pop("gamma"),
        cfg["sigma"],
        cfg["limit"],
        cfg["mode"],
        cfg["handling"],
        5.0,
        500.0,
        motor_damping_N_m_s_per_rad=cfg["kv"],
        **adaptation,
    )
    nominal = build_model(load_geometry(cfg["geometry"]), with_overrides(params, NOMINAL))
    return plant, gains, nominal


def direct_core(name: str, scenario) -> float:
    plant, gains, model = _core(name)
    start = time.perf_counter()
    run_closed_loop(
        plant,
        gains,
        model,
        paper_6dof(),
        scenario.step_s,
        scenario.stop_time_s,
        disturbance=lambda e, de: SCENARIOS[name]["scales"] * paper_disturbance(e, de, 1.5, 9.81),
    )
    return time.perf_counter() - start


@njit(cache=True)
def _compiled_loop(
    steps,
    h,
    centre,
    amplitude,
    omega,
    reference,
    xi,
    memory,
    zeta,
    gains,
    nominal,
    tau,
    T_cmd,
    z_hat,
    e,
    y,
    held_tau,
    held_w,
    model,
    rest0,
    rigid,
    max_substep,
    T,
    out,
    coefficients,
    scale,
) -> int:
    """The direct loop's physics with no Python at all: trajectory, disturbance, control law and
    plant step, each step; returns the steps done (fewer if the plant diverged)."""
    m = rest0.shape[0]
    for k in range(steps):
        sine_into(centre, amplitude, omega, k * h, reference)
        Xd, dXd, ddXd = reference[:6], reference[6:12], reference[12:]
        X, dX, dtheta = out[:6], out[6:12], out[12 + m : 12 + 2 * m]
        disturbance_into(
            Xd, dXd, X, dX, coefficients[0], coefficients[1], coefficients[2], 0.0, scale, held_w
        )
        control_step(
            Xd, dXd, ddXd, X, dX, dtheta, xi, memory, gains, nominal, h, tau, T_cmd, z_hat, e, zeta
        )
        held_tau[:] = tau
        if step_with_outputs(y, held_tau, held_w, model, rest0, rigid, h, max_substep, T, out) < 0:
            return k
    return steps


def compiled_core(name: str, scenario) -> float:
    """Seconds of :func:`_compiled_loop` over the scenario (compiled before the clock starts)."""
    plant, gains, model = _core(name)
    out = np.zeros(12 + 4 * plant.n_wires)
    plant.write_outputs(out)
    tau, T_cmd = np.zeros(plant.n_wires), np.zeros(plant.n_wires)
    held_tau, held_w = plant.held_inputs()
    trajectory = paper_6dof()

    def run(steps: int) -> int:
        return _compiled_loop(
            steps,
            scenario.step_s,
            trajectory.centre,
            trajectory.amplitude,
            trajectory.omega_rad_per_s,
            np.zeros(18),
            np.zeros((5, 6)),
            new_memory(),
            np.zeros(6),
            gains,
            model,
            tau,
            T_cmd,
            np.zeros(6),
            np.zeros(6),
            plant.y,
            held_tau,
            held_w,
            plant.model,
            plant.rest0_m,
            plant.rigid,
            plant.max_substep_s,
            plant.tension_N,
            out,
            PAPER_COEFFICIENTS,
            SCENARIOS[name]["scales"],
        )

    run(0)
    steps = int(round(scenario.stop_time_s / scenario.step_s))
    start = time.perf_counter()
    done = run(steps)
    elapsed = time.perf_counter() - start
    if done != steps:
        raise RuntimeError(
            f"{name}: the compiled loop's plant diverged after {done} of {steps} steps"
        )
    return elapsed
