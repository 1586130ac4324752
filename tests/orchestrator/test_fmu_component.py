"""FmuComponent's per-step calls, compiled (one call into fmu_step.c) or through ctypes one by
one, read what FMPy's own getters read, of every type, and name the call that failed."""

from __future__ import annotations

import numpy as np
import pytest

from component_api.errors import CosimError
from orchestrator.cosim import fmu_step
from orchestrator.cosim.fmu_component import FmuComponent


@pytest.fixture(params=["compiled", "ctypes"])
def calls(request, monkeypatch):
    """The FMU calls of a step from the compiled step, or one by one through ctypes."""
    if request.param == "ctypes":
        monkeypatch.setattr(fmu_step, "load", lambda: None)
    else:
        assert fmu_step.load() is not None, "no C compiler: the compiled step is not tested"
    return request.param


def _initialized(name, path, parameters, calls):
    comp = FmuComponent(name, path, parameters)
    comp.initialize(0.0)
    assert (comp._native_step is not None) == (calls == "compiled")
    return comp


def _fmpy_outputs(comp: FmuComponent) -> np.ndarray:
    """Every output through FMPy's API (its own argument conversion), in output order."""
    values = []
    for name in comp.outputs:
        var = comp.variables[name]
        getter = {
            "Real": comp._fmu.getReal,
            "Integer": comp._fmu.getInteger,
            "Boolean": comp._fmu.getBoolean,
        }[var.type]
        values.append(float(getter([var.valueReference])[0]))
    return np.array(values)


@pytest.mark.parametrize("limit_N_m, saturated", [(100.0, 0.0), (1e-4, 1.0)])
def test_controller_outputs_of_every_type_match_fmpys_getters(
    built_fmus, calls, limit_N_m, saturated
):
    comp = _initialized(
        "controller", built_fmus["RBFAdaptivePD"], {"torque_limit_N_m": limit_N_m}, calls
    )
    try:
        rng = np.random.default_rng(5)
        pose = {"X[3]": -0.582, "Xd[3]": -0.582}
        base = np.array([pose.get(n, 0.0) for n in comp.inputs])
        for k in range(5):
            comp.in_values[:] = base + 1e-3 * rng.normal(size=len(comp.inputs))
            comp.advance(k * 1e-3, 1e-3)
            np.testing.assert_array_equal(comp.out_values, _fmpy_outputs(comp))
        flags = {
            n: comp.out_values[comp.outputs.index(n)] for n in ("saturated", "tensions_feasible")
        }
        # each flag in its own place
        assert flags == {"saturated": saturated, "tensions_feasible": 1.0}
    finally:
        comp.terminate()


def test_plant_outputs_of_every_type_match_fmpys_getters_while_wires_go_slack(built_fmus, calls):
    comp = _initialized("plant", built_fmus["WDPRPlant"], {"wire_model": "elastic"}, calls)
    try:
        hold = np.array(
            [comp.out_values[comp.outputs.index(f"tau_hold[{i}]")] for i in range(1, 9)]
        )
        comp.in_values[[comp.inputs.index(f"tau[{i}]") for i in range(1, 9)]] = hold
        comp.in_values[comp.inputs.index("tau[3]")] = -0.05  # drive 3 pays out wire hard
        slack = []
        for k in range(40):
            comp.advance(k * 1e-3, 1e-3)
            np.testing.assert_array_equal(comp.out_values, _fmpy_outputs(comp))
            slack.append(comp.out_values[comp.outputs.index("n_slack")])
        assert max(slack) >= 1  # the Integer output was exercised with values other than 0
    finally:
        comp.terminate()


def test_a_refused_input_is_reported_as_the_fmi2SetReal_that_failed_and_when(built_fmus, calls):
    comp = _initialized("controller", built_fmus["RBFAdaptivePD"], {}, calls)
    try:
        comp.in_values[[comp.inputs.index("X[3]"), comp.inputs.index("Xd[3]")]] = -0.582
        comp.advance(0.0, 1e-3)
        comp.in_values[comp.inputs.index("Xd[1]")] = np.nan
        with pytest.raises(
            CosimError,
            match=r"controller: fmi2SetReal failed at t = 0.001000 s: .*Xd\[1\] = nan is not finite",
        ):
            comp.advance(1e-3, 1e-3)
    finally:
        comp.terminate()


def test_the_compiled_library_is_built_once_into_the_cache_and_is_skipped_without_a_compiler(
    monkeypatch, tmp_path
):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.delenv(fmu_step.DISABLE, raising=False)
    monkeypatch.delenv("CC", raising=False)
    assert fmu_step.library.__wrapped__() is not None
    assert len(list((tmp_path / "wdpr-cosim" / "fmu_step").glob("*/fmu_step.so"))) == 1
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "other"))
    monkeypatch.setenv("CC", str(tmp_path / "no-such-compiler"))
    assert (
        fmu_step.library.__wrapped__() is None
    )  # the master then steps in Python, the FMUs through ctypes
    monkeypatch.delenv("CC")
    monkeypatch.setenv(fmu_step.DISABLE, "1")
    assert fmu_step.library.__wrapped__() is None


def test_a_cached_library_that_does_not_load_is_built_again(monkeypatch, tmp_path):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.delenv(fmu_step.DISABLE, raising=False)
    monkeypatch.delenv("CC", raising=False)
    library = fmu_step.library_path(fmu_step._compiler())
    library.parent.mkdir(parents=True)
    library.write_bytes(b"\x7fELF cut short")  # as if a crash had cut it short
    assert fmu_step.library.__wrapped__() is not None
    assert library.stat().st_size > 100


def test_input_copies_must_be_contiguous_float64_runs_of_one_length(built_fmus):
    comp = FmuComponent("plant", built_fmus["WDPRPlant"], {})
    source = np.zeros(20)
    with pytest.raises(ValueError, match="plant: an input copy needs two contiguous float64 runs"):
        comp.take_input_copies(((comp.in_values[:8], source[:16:2]),))  # a strided source
    with pytest.raises(ValueError, match="of one length"):
        comp.take_input_copies(((comp.in_values[:8], source[:7]),))
    comp.take_input_copies(((comp.in_values[:8], source[:8]),))
