"""Oracle: the plant FMU's outputs equal a direct call of the wdpr core with the same inputs."""

from __future__ import annotations

import numpy as np
import pytest

from tests.conformance.conftest import CASES, run
from tests.conformance.harness import Loaded
from wdpr.equilibrium import static_equilibrium
from wdpr.geometry import load_geometry
from wdpr.model import build_model
from wdpr.params import load_physical_params, with_overrides
from wdpr.plant import Plant
from wdpr.trajectories import NOMINAL_POSE


@pytest.mark.parametrize("wire_model", ["elastic", "rigid"])
def test_plant_fmu_outputs_equal_a_direct_core_simulation(fmu_paths, wire_model):
    inst = (
        Loaded(fmu_paths["WDPRPlant"])
        .instantiate()
        .init({"wire_model": wire_model, "mass_kg": 2.0})
    )
    case = CASES["WDPRPlant"]
    memo: dict = {}
    fmu_rows = run(inst, case, 200, memo=memo)

    params = with_overrides(load_physical_params(), {"end_effector.mass_kg": 2.0})
    model = build_model(load_geometry("feasible"), params)
    rigid = wire_model == "rigid"
    eq = static_equilibrium(
        model, NOMINAL_POSE, rigid, params.wire.tension_min_N, params.wire.tension_max_N
    )
    np.testing.assert_array_equal(memo["hold"], eq.tau0_N_m)
    plant = Plant(
        model,
        eq.y0,
        eq.rest0_m,
        rigid,
        params.integration.rigid_substep_s if rigid else params.integration.elastic_substep_s,
    )
    out = np.empty(12 + 4 * 8)
    core_rows, t = [], 0.0
    for _ in range(200):
        tau = np.array(list(case.inputs(inst, t, memo).values()))
        plant.step(1e-3, tau, np.zeros(6))
        t += 1e-3
        plant.write_outputs(out)
        core_rows.append(np.concatenate([out, eq.tau0_N_m]))
    np.testing.assert_allclose(fmu_rows, np.array(core_rows), rtol=0, atol=1e-12)
    moved = np.max(np.abs(fmu_rows[-1, :6] - NOMINAL_POSE))
    assert moved > 1e-4  # the torque wave really moved the platform
    inst.close()


def test_slack_wire_is_a_logged_warning_not_an_error(fmu_paths):
    inst = Loaded(fmu_paths["WDPRPlant"]).instantiate().init()
    tau_refs = inst.refs([f"tau[{i}]" for i in range(1, 9)])
    hold = inst.get([f"tau_hold[{i}]" for i in range(1, 9)])
    slack_input = hold.copy()
    slack_input[2] = -0.05  # drive 3 pays out wire hard
    t = 0.0
    for _ in range(50):
        inst.fmu.setReal(tau_refs, slack_input.tolist())
        inst.fmu.doStep(t, 1e-3)  # raises on any status above warning
        t += 1e-3
    warnings = [m for s, _, m in inst.messages if s == 1]
    assert any("wire(s) [3] slack" in m for m in warnings), inst.messages
    assert inst.fmu.getInteger([inst.vr["n_slack"]])[0] >= 1
    assert inst.get(["T[3]"])[0] == 0.0
    inst.close()


def test_infeasible_initial_pose_is_refused_with_its_tension_margin(fmu_paths):
    inst = Loaded(fmu_paths["WDPRPlant"]).instantiate()
    inst.fmu.setupExperiment(startTime=0.0)
    inst.fmu.setString([inst.vr["geometry"]], ["table1"])
    inst.fmu.enterInitializationMode()
    assert inst.status_of("fmi2ExitInitializationMode") == 3
    message = [m for s, _, m in inst.messages if s == 3][-1]
    assert (
        "no static equilibrium with 5 N <= T <= 500 N" in message
        and "best tension margin" in message
    )
    inst.fmu.freeInstance()


@pytest.mark.parametrize(
    "logging_on, categories, info_expected",
    [
        (False, [], False),
        (True, [], True),
        (True, ["logAll"], True),
        (True, ["logStatusError"], False),
    ],
)
def test_debug_logging_categories_are_honoured(fmu_paths, logging_on, categories, info_expected):
    inst = Loaded(fmu_paths["WDPRPlant"]).instantiate()
    inst.fmu.setDebugLogging(logging_on, categories)
    inst.init()
    infos = [m for s, _, m in inst.messages if s == 0]
    assert bool(infos) == info_expected, inst.messages
    if info_expected:
        assert "initial equilibrium" in infos[0]
    # errors are reported whatever the filter
    assert inst.status_of("fmi2DoStep", 1.0, 1e-3, 1) == 3
    assert any(s == 3 for s, _, _ in inst.messages)
    inst.close()
