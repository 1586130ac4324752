"""The compiled doStep (fmu_runtime.native, pyfmi2_step.c) against the slave's own Python do_step:
the same FMU and the same calls give bit for bit the same outputs, messages, errors and state."""

from __future__ import annotations

import gc
import itertools

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from fmu_runtime.errors import FmiCallError
from fmu_runtime.native import PYTHON_STEP_ENV, ArgumentTable
from fmu_runtime.slave_base import ArraySlave
from tests.conformance.conftest import controller_inputs, disturbance_inputs, no_inputs
from tests.conformance.harness import Loaded

_names = itertools.count()


def _slave(name: str) -> ArraySlave:
    """The slave object behind an FMU instance (the FMU runs its Python in this process)."""
    found = [o for o in gc.get_objects() if isinstance(o, ArraySlave) and o.instance_name == name]
    assert len(found) == 1, found
    return found[0]


def _slack_torques(inst: Loaded, t: float, memo: dict) -> dict[str, float]:
    """Holding torques with a wave, and drive 3 paying out wire for 20 ms: wires go slack (or,
    rigid, push) and come back."""
    if "hold" not in memo:
        memo["hold"] = inst.get([f"tau_hold[{i}]" for i in range(1, 9)])
    tau = memo["hold"] * (1.0 + 0.3 * np.sin(2 * np.pi * 5.0 * t + np.arange(8)))
    if 0.01 <= t < 0.03:
        tau[2] = -0.05
    return {f"tau[{i + 1}]": float(v) for i, v in enumerate(tau)}


def _runaway_torques(inst: Loaded, t: float, memo: dict) -> dict[str, float]:
    return {f"tau[{i + 1}]": 1e3 * (-1) ** i for i in range(8)}


def drive(path, parameters, inputs, steps: int, h: float, python_step: bool, monkeypatch):
    """Run an instance; returns (rows of every output, messages, FMU state bytes or the error
    text, how many doSteps went through the slave's Python do_step)."""
    if python_step:
        monkeypatch.setenv(PYTHON_STEP_ENV, "1")
    else:
        monkeypatch.delenv(PYTHON_STEP_ENV, raising=False)
    name = f"native-{next(_names)}"
    inst = Loaded(path, name).instantiate().init(parameters)
    slave = _slave(name)
    calls = []
    do_step = slave.do_step
    # the C layer looks the method up on every call
    slave.do_step = lambda t, h: calls.append(t) or do_step(t, h)
    kinds = {
        k: [
            v.valueReference
            for v in inst.md.modelVariables
            if v.causality == "output" and v.type == k
        ]
        for k in ("Real", "Integer", "Boolean")
    }
    rows, memo, end = [], {}, None
    for k in range(steps):
        # the communication points k h, not a sum of steps (which differs in the last bits): a
        # sampled block samples at them, whichever path serves the step
        t = k * h
        values = inputs(inst, t, memo)
        inst.fmu.setReal(inst.refs(values), list(values.values()))
        try:
            inst.fmu.doStep(t, h)
        except FMICallException:
            end = inst.messages[-1][2]
            break
        rows.append(
            inst.fmu.getReal(kinds["Real"])
            + [float(v) for v in inst.fmu.getInteger(kinds["Integer"])]
            + [float(v) for v in inst.fmu.getBoolean(kinds["Boolean"])]
        )
    if end is None:
        state = inst.fmu.getFMUstate()
        end = inst.fmu.serializeFMUstate(state)
        inst.fmu.freeFMUstate(state)
    messages = list(inst.messages)
    inst.close()
    return np.array(rows), messages, end, len(calls)


CASES = {
    "plant, rigid wires, wires pushing": (
        "WDPRPlant",
        {"wire_model": "rigid"},
        _slack_torques,
        60,
        1e-3,
    ),
    "plant, elastic wires, a wire slack": (
        "WDPRPlant",
        {"wire_model": "elastic"},
        _slack_torques,
        60,
        1e-3,
    ),
    "plant, diverging": ("WDPRPlant", {"wire_model": "rigid"}, _runaway_torques, 400, 1e-3),
    "controller, pseudo-inverse, saturating": (
        "RBFAdaptivePD",
        {"torque_limit_N_m": 0.05},
        controller_inputs,
        60,
        5e-4,
    ),
    "controller, bounded, infeasible and back": (
        "RBFAdaptivePD",
        {"tension_handling": "bounded", "tension_max_N": 12.0},
        controller_inputs,
        80,
        5e-4,
    ),
    "trajectory, eq. (36)": ("WDPRTrajectory", {}, no_inputs, 400, 5e-4),
    "trajectory, prototype 1-DOF": (
        "WDPRTrajectory",
        {"trajectory": "prototype-1dof"},
        no_inputs,
        400,
        5e-4,
    ),
    "disturbance, scaled, with the weight": (
        "WDPRDisturbance",
        {"include_weight": True, "d2": 40.0, "axis_scales[4]": 0.1},
        disturbance_inputs,
        400,
        5e-4,
    ),
}
# the cases whose compiled step leaves some steps to Python to finish (a warning, an error)
FINISH_IN_PYTHON = {"WDPRPlant", "RBFAdaptivePD"}


@pytest.mark.parametrize("case", sorted(CASES))
def test_compiled_step_gives_what_the_python_step_gives_bit_for_bit(case, fmu_paths, monkeypatch):
    fmu, parameters, inputs, steps, h = CASES[case]
    rows, messages, end, calls = drive(
        fmu_paths[fmu], parameters, inputs, steps, h, False, monkeypatch
    )
    rows_py, messages_py, end_py, calls_py = drive(
        fmu_paths[fmu], parameters, inputs, steps, h, True, monkeypatch
    )
    assert calls_py == len(rows_py) + isinstance(end_py, str)  # every doStep through Python ...
    # ... and none: the compiled step served them all, messages and errors included
    assert calls == 0
    assert rows.shape == rows_py.shape and rows.shape[0] > 0
    np.testing.assert_array_equal(rows, rows_py)
    assert messages == messages_py
    assert end == end_py  # the state after the run (time, plant state, counters) or the error
    warned = [m for s, _, m in messages if s == 1]
    if "diverging" in case:
        assert isinstance(end, str) and "the plant diverged" in end, end
    else:
        assert isinstance(end, bytes)
        # the case really took the path that finishes a step in Python
        assert bool(warned) == (fmu in FINISH_IN_PYTHON), messages


def test_a_bad_do_step_is_refused_by_the_python_checks_with_the_compiled_step_on(
    fmu_paths, monkeypatch
):
    monkeypatch.delenv(PYTHON_STEP_ENV, raising=False)
    inst = Loaded(fmu_paths["WDPRPlant"], "native-bad").instantiate().init()
    inst.fmu.doStep(0.0, 1e-3)
    for t, h in ((0.5, 1e-3), (1e-3, -1.0), (1e-3, float("nan")), (1e-3, 2.0)):
        assert inst.status_of("fmi2DoStep", t, h, 1) == 3
    assert "does not match the FMU's time 0.001" in inst.messages[-4][2]
    assert "communicationStepSize = nan must be in (0, 1] s" in inst.messages[-2][2]
    # beyond the maximum the C layer does not run the compiled step: Python refuses it
    assert "communicationStepSize = 2.0 must be in (0, 1] s" in inst.messages[-1][2]
    inst.fmu.doStep(1e-3, 1e-3)  # and the instance steps on
    inst.close()


def test_a_compiled_step_that_raised_is_an_error_naming_the_time(fmu_paths):
    slave = type("S", (ArraySlave,), {"VARIABLES": []})(instance_name="s", resources=None)
    with pytest.raises(FmiCallError, match=r"compiled step raised an exception at t = 0\.250000 s"):
        slave.finish_native_step(0.25, 1e-3, 0)
    assert slave.time_s == 0.0  # not advanced


def test_argument_table_refuses_what_compiled_code_cannot_read():
    table = ArgumentTable()
    with pytest.raises(ValueError, match=r"slot 0: .* got ndarray float32 \(3,\)"):
        table.add(np.zeros(3, dtype=np.float32))
    with pytest.raises(ValueError, match=r"slot 0: .* got ndarray float64 \(4, 2\)"):
        table.add(np.zeros((2, 4)).T)
    assert table.add(np.zeros(3)) == 0 and table.add(2.5) == 1
    words = table.finish()
    assert words[0] == 2 and list(words[2:4]) == [3, 1] and list(words[5:7]) == [1, 1]


@pytest.mark.parametrize("fmu", ["WDPRPlant", "RBFAdaptivePD"])
def test_a_python_step_after_compiled_ones_binds_its_entry_point_and_agrees(
    fmu, fmu_paths, monkeypatch
):
    monkeypatch.delenv(PYTHON_STEP_ENV, raising=False)
    path, h = fmu_paths[fmu], 5e-4
    inputs = {"WDPRPlant": _slack_torques, "RBFAdaptivePD": controller_inputs}[fmu]
    pair = [Loaded(path, f"native-{next(_names)}").instantiate().init() for _ in range(2)]
    memo, t = {}, 0.0
    for k in range(4):
        values = inputs(pair[0], t, memo)
        for inst in pair:
            inst.fmu.setReal(inst.refs(values), list(values.values()))
        pair[0].fmu.doStep(t, h)
        if k < 3:
            pair[1].fmu.doStep(t, h)
        else:  # the slave's own do_step, as the C layer calls it when it has no plan
            assert _slave(pair[1].name).native is not None
            _slave(pair[1].name).do_step(t, h)
        t += h
    outputs = pair[0].refs(pair[0].outputs())
    np.testing.assert_array_equal(pair[1].fmu.getReal(outputs), pair[0].fmu.getReal(outputs))
    for inst in pair:
        inst.close()
