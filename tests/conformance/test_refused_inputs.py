"""Inputs the FMUs used to meet with "internal error" or with a call that did not return: each is
now refused with fmi2Error and a message naming the cause."""

from __future__ import annotations

import ctypes
import time

import pytest

from tests.conformance.harness import Loaded
from wdpr.geometry import GEOMETRY_DIR

FMI2_OK, FMI2_ERROR = 0, 3
one = ctypes.c_uint * 1


def _errors(inst: Loaded) -> list[str]:
    return [m for s, _, m in inst.messages if s == FMI2_ERROR]


def _exit_with(path, strings: dict[str, str] | None = None, reals: dict | None = None) -> Loaded:
    inst = Loaded(path).instantiate()
    inst.fmu.setupExperiment(startTime=0.0)
    for name, text in (strings or {}).items():
        ok = inst.status_of("fmi2SetString", one(inst.vr[name]), 1, (ctypes.c_char_p * 1)(text))
        assert ok == FMI2_OK
    for name, value in (reals or {}).items():
        inst.set(name, value)
    inst.fmu.enterInitializationMode()
    assert inst.status_of("fmi2ExitInitializationMode") == FMI2_ERROR
    return inst


def test_a_step_beyond_the_documented_maximum_is_refused_at_once(case):
    _, path = case
    inst = Loaded(path).instantiate().init()
    start = time.perf_counter()
    status = inst.status_of("fmi2DoStep", ctypes.c_double(0.0), ctypes.c_double(1e5), 1)
    assert status == FMI2_ERROR and time.perf_counter() - start < 1.0  # it ran 7.7 s per 1000 s
    assert "communicationStepSize = 100000.0 must be in (0, 1] s" in _errors(inst)[-1]
    inst.fmu.doStep(0.0, 1.0)  # the maximum itself is a step
    inst.close()


def _string_parameter(inst: Loaded) -> str | None:
    return next((n for n, v in inst.variables.items() if v.type == "String"), None)


def _with_geometry(path) -> Loaded:
    inst = Loaded(path)
    if "geometry" not in inst.variables:
        pytest.skip(f"{path.stem} has no geometry parameter")
    return inst


def test_a_string_that_is_not_utf8_is_refused_before_the_slave_sees_it(case):
    _, path = case
    inst = Loaded(path).instantiate()
    bad = (ctypes.c_char_p * 1)(b"feas\xffible")
    name = _string_parameter(inst)
    if name is None:
        pytest.skip(f"{path.stem} has no String variable")
    assert inst.status_of("fmi2SetString", one(inst.vr[name]), 1, bad) == FMI2_ERROR
    assert "is not UTF-8 text" in _errors(inst)[-1]
    inst.init()  # the start value is still there: the instance initialises
    inst.close()


def test_a_geometry_name_no_file_can_have_is_an_unknown_geometry(case):
    _, path = case
    _with_geometry(path)
    inst = _exit_with(path, {"geometry": b"x" * 100_000})
    message = _errors(inst)[-1]
    assert "(100000 characters) is unknown; available:" in message
    assert "internal error" not in message and len(message) < 400
    inst.fmu.freeInstance()


@pytest.mark.parametrize("wires", [7, 9])
def test_a_geometry_of_another_wire_count_is_refused_at_initialisation(case, tmp_path, wires):
    _, path = case
    _with_geometry(path)
    text = (GEOMETRY_DIR / "feasible.toml").read_text()
    head, *blocks = text.split("\n[[wire]]\n")
    assert len(blocks) == 8
    blocks = blocks[:wires] if wires < 8 else [*blocks, blocks[0].replace("0.5447", "0.6")]
    geometry = tmp_path / f"wires{wires}.toml"
    geometry.write_text("\n[[wire]]\n".join([head, *blocks]))
    inst = _exit_with(path, {"geometry": str(geometry).encode()})
    assert f"has {wires} wires; this FMU's" in _errors(inst)[-1]
    inst.fmu.freeInstance()


@pytest.mark.parametrize("gain", ["Kp[3]", "Kd[5]"])
def test_a_zero_gain_is_refused_naming_it(fmu_paths, gain):
    inst = _exit_with(fmu_paths["RBFAdaptivePD"], reals={gain: 0.0})
    message = _errors(inst)[-1]
    assert f"{gain} = 0.0 must be > 0" in message and "internal error" not in message
    inst.fmu.freeInstance()


def test_an_unknown_debug_logging_category_is_refused_and_changes_nothing(case):
    _, path = case
    inst = Loaded(path).instantiate()
    known = (ctypes.c_char_p * 2)(b"logStatusError", b"logAll")
    assert inst.status_of("fmi2SetDebugLogging", 1, 2, known) == FMI2_OK
    unknown = (ctypes.c_char_p * 2)(b"logAll", b"logEverything")
    assert inst.status_of("fmi2SetDebugLogging", 1, 2, unknown) == FMI2_ERROR
    assert "category 1 'logEverything' is not one of this FMU's" in _errors(inst)[-1]
    inst.fmu.freeInstance()
