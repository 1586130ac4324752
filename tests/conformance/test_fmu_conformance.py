"""FMI 2.0 co-simulation conformance of every FMU we build, through FMPy with real binaries."""

from __future__ import annotations

import ctypes

import numpy as np
import pytest
from fmpy.validation import validate_fmu

from tests.conformance.conftest import run
from tests.conformance.harness import Loaded

FMI2_OK, FMI2_ERROR = 0, 3


def test_model_description_passes_fmpy_validation(case):
    _, path = case
    assert validate_fmu(str(path)) == []


def test_life_cycle_runs_twice_in_one_process_with_identical_results(case):
    c, path = case
    results = []
    for attempt in range(2):
        inst = Loaded(path, f"run{attempt}").instantiate().init()
        results.append(run(inst, c, 50))
        inst.close()
    assert np.array_equal(results[0], results[1])
    assert np.all(np.isfinite(results[0]))


def test_two_instances_run_side_by_side_without_sharing_state(case):
    c, path = case
    a, b = Loaded(path, "a").instantiate().init(), Loaded(path, "b").instantiate().init()
    ra = run(a, c, 20)
    rb = run(b, c, 20)
    assert np.array_equal(ra, rb)
    a.close()
    b.close()


def test_reset_restores_start_values(case):
    c, path = case
    inst = Loaded(path).instantiate()
    first_param = next(
        n for n, v in inst.variables.items() if v.causality == "parameter" and v.type == "Real"
    )
    start = float(inst.variables[first_param].start)
    inst.init({first_param: start * 1.5})
    changed = run(inst, c, 10)
    inst.fmu.reset()
    inst.init()
    assert inst.get([first_param])[0] == start
    fresh = Loaded(path, "fresh").instantiate().init()
    assert np.array_equal(run(inst, c, 10), run(fresh, c, 10))
    assert not np.array_equal(changed, run(Loaded(path, "x").instantiate().init(), c, 10))
    inst.close()
    fresh.close()


def test_state_get_set_and_serialize_give_bit_identical_futures(case):
    c, path = case
    inst = Loaded(path).instantiate().init()
    memo: dict = {}
    run(inst, c, 30, memo=memo)
    state = inst.fmu.getFMUstate()
    t = 30 * c.step_s
    after = run(inst, c, 30, t0=t, memo=memo)
    inst.fmu.setFMUstate(state)
    again = run(inst, c, 30, t0=t, memo=memo)
    assert np.array_equal(after, again)
    blob = inst.fmu.serializeFMUstate(state)
    inst.fmu.freeFMUstate(state)
    fresh = Loaded(path, "fresh").instantiate().init()
    restored = fresh.fmu.deSerializeFMUstate(blob)
    fresh.fmu.setFMUstate(restored)
    fresh.fmu.freeFMUstate(restored)
    assert np.array_equal(run(fresh, c, 30, t0=t, memo=memo), after)
    inst.close()
    fresh.close()


def test_variable_step_sizes_agree_with_fixed_steps(case):
    """Same inputs, same end time: what integrates over time agrees within integrator tolerance.
    (A sampled controller's outputs depend on when it samples; its weights must not.)"""
    c, path = case
    fixed = Loaded(path, "fixed").instantiate().init()
    rng = np.random.default_rng(3)
    sizes = rng.uniform(0.3, 1.7, 100) * c.step_s
    sizes *= 100 * c.step_s / sizes.sum()
    variable = Loaded(path, "variable").instantiate().init()
    hold = {}

    def constant(inst, t, memo, _case=c):  # inputs must not depend on t for a fair comparison
        return dict(_case.inputs(inst, 0.0, hold).items())

    const_case = type(c)(c.name, constant, c.bad_parameters, c.step_s)
    if c.state_outputs == ():  # a memory-less block: its outputs are samples at the step's start
        a, b = run(fixed, const_case, 100), run(variable, const_case, 100, step_sizes=sizes)
        assert np.any(a != 0.0)
        # whatever the steps, the outputs are the sample at the start of the last one: what a
        # fresh instance started there gives after one step
        start = 0.0
        for h in sizes[:-1]:  # summed as the FMU sums its time
            start += float(h)
        again = Loaded(path, "again").instantiate().init(start=start)
        np.testing.assert_array_equal(b[-1], run(again, const_case, 1, t0=start)[-1])
        return
    columns = [fixed.outputs().index(n) for n in (c.state_outputs or fixed.outputs())]
    a = run(fixed, const_case, 100)[-1, columns]
    b = run(variable, const_case, 100, step_sizes=sizes)[-1, columns]
    assert np.any(a != 0.0)
    np.testing.assert_allclose(a, b, rtol=1e-6, atol=1e-8)
    fixed.close()
    variable.close()


def _last_error(inst: Loaded) -> str:
    errors = [m for s, _, m in inst.messages if s == FMI2_ERROR]
    assert errors, f"no error message was logged; got {inst.messages}"
    return errors[-1]


def test_bad_parameters_are_refused_with_a_message_naming_them(case):
    c, path = case
    for name, bad in c.bad_parameters.items():
        inst = Loaded(path).instantiate()
        inst.fmu.setupExperiment(startTime=0.0)
        kind = inst.variables[name].type
        vr = (ctypes.c_uint * 1)(inst.vr[name])
        if kind == "String":
            status = inst.status_of("fmi2SetString", vr, 1, (ctypes.c_char_p * 1)(bad.encode()))
            assert status == FMI2_OK  # strings are checked when the model is built
            inst.fmu.enterInitializationMode()
            status = inst.status_of("fmi2ExitInitializationMode")
        else:
            status = inst.status_of("fmi2SetReal", vr, 1, (ctypes.c_double * 1)(bad))
        assert status == FMI2_ERROR, name
        assert name in _last_error(inst)
        inst.fmu.freeInstance()


def test_bad_calls_return_fmi2error_with_a_logged_message(case):
    c, path = case
    inst = Loaded(path).instantiate()
    one = ctypes.c_uint * 1
    real = ctypes.c_double * 1
    # out of sequence: stepping and reading before initialisation
    assert inst.status_of("fmi2DoStep", 0.0, c.step_s, 1) == FMI2_ERROR
    assert "fmi2DoStep: not allowed in instantiated" in _last_error(inst)
    assert inst.status_of("fmi2GetReal", one(0), 1, real()) == FMI2_ERROR
    inst.init()
    # a source (the trajectory) has none
    an_input = next((n for n, v in inst.variables.items() if v.causality == "input"), None)
    an_output = inst.outputs()[0]
    a_param = next(
        n for n, v in inst.variables.items() if v.causality == "parameter" and v.type == "Real"
    )
    for value in (float("nan"), float("inf"), -float("inf")) if an_input else ():
        assert inst.status_of("fmi2SetReal", one(inst.vr[an_input]), 1, real(value)) == FMI2_ERROR
        assert f"{an_input} = " in _last_error(inst) and "not finite" in _last_error(inst)
    assert inst.status_of("fmi2SetReal", one(10**6), 1, real(1.0)) == FMI2_ERROR
    assert "value reference 1000000 is not a variable" in _last_error(inst)
    assert inst.status_of("fmi2GetReal", one(10**6), 1, real()) == FMI2_ERROR
    assert inst.status_of("fmi2SetReal", one(inst.vr[an_output]), 1, real(1.0)) == FMI2_ERROR
    assert "is an output and cannot be set" in _last_error(inst)
    assert inst.status_of("fmi2SetReal", one(inst.vr[a_param]), 1, real(1.0)) == FMI2_ERROR
    assert "fixed parameter" in _last_error(inst)
    for size in (0.0, -1e-3, float("nan")):
        assert inst.status_of("fmi2DoStep", 0.0, size, 1) == FMI2_ERROR
        assert "communicationStepSize" in _last_error(inst)
    assert inst.status_of("fmi2DoStep", 0.25, c.step_s, 1) == FMI2_ERROR
    assert "does not match the FMU's time 0.0" in _last_error(inst)
    assert inst.status_of("fmi2EnterInitializationMode") == FMI2_ERROR
    # after every refusal the instance still works and is unchanged
    assert np.all(np.isfinite(run(inst, c, 5)))
    inst.close()


def test_repeated_get_and_set_with_the_same_references_follow_phase_reset_and_state(case):
    """The C layer serves repeated calls with the same value references without Python (its
    plans); they must still refuse what the checks refuse, and see resets and restored states."""
    _c, path = case
    inst = Loaded(path).instantiate()
    param = next(
        n for n, v in inst.variables.items() if v.causality == "parameter" and v.type == "Real"
    )
    an_input = next((n for n, v in inst.variables.items() if v.causality == "input"), None)
    if an_input is None:
        pytest.skip("a source FMU (the trajectory) has no input to set")
    start = float(inst.variables[param].start)
    p_vr, i_vr = (ctypes.c_uint * 1)(inst.vr[param]), (ctypes.c_uint * 1)(inst.vr[an_input])
    real = ctypes.c_double * 1

    def got(vr) -> float:
        out = real()
        assert inst.status_of("fmi2GetReal", vr, 1, out) == FMI2_OK
        return out[0]

    inst.fmu.setupExperiment(startTime=0.0)
    inst.fmu.enterInitializationMode()
    for _ in range(3):  # the same references, again and again: planned after the first call
        assert inst.status_of("fmi2SetReal", p_vr, 1, real(start * 1.5)) == FMI2_OK
        assert got(p_vr) == start * 1.5
    inst.fmu.exitInitializationMode()
    # a plan of the last phase does not hold
    assert inst.status_of("fmi2SetReal", p_vr, 1, real(start)) == FMI2_ERROR
    assert "fixed parameter" in _last_error(inst) and got(p_vr) == start * 1.5
    for _ in range(3):
        assert inst.status_of("fmi2SetReal", i_vr, 1, real(0.25)) == FMI2_OK
    assert inst.status_of("fmi2SetReal", i_vr, 1, real(float("nan"))) == FMI2_ERROR
    assert "not finite" in _last_error(inst) and got(i_vr) == 0.25  # refused, and nothing changed
    state = inst.fmu.getFMUstate()
    assert inst.status_of("fmi2SetReal", i_vr, 1, real(0.5)) == FMI2_OK and got(i_vr) == 0.5
    inst.fmu.setFMUstate(state)
    assert got(i_vr) == 0.25
    inst.fmu.freeFMUstate(state)
    inst.fmu.reset()
    # instantiated again: no reads yet
    assert inst.status_of("fmi2GetReal", p_vr, 1, real()) == FMI2_ERROR
    inst.fmu.setupExperiment(startTime=0.0)
    inst.fmu.enterInitializationMode()
    assert got(p_vr) == start  # the reset's fresh values, not the old instance's array
    inst.fmu.exitInitializationMode()
    inst.close()
