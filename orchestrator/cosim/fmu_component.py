"""An FMU as a co-simulation component, through FMPy's FMI 2.0 bindings.

Value references are resolved once by name; every step passes preallocated arrays straight to
fmi2SetReal / fmi2DoStep / fmi2Get*, outputs straight into ``out_values`` (which the master
holds for the component's whole life). FMPy loads the binary and makes the life-cycle calls.
The calls of a step are made by the compiled step (``fmu_step.c``: the same FMI functions of
the FMU, in the same order, from C in one call; 3-4 us a step less for the two FMUs of a
scenario) or, without a C compiler, through ctypes prototypes that take ready-made ctypes
objects (see :func:`_lean`). Each FMI status goes through one check that turns a failure into
a CosimError naming the component, the function and the time, with the messages the FMU
logged. The FMU's log messages also reach the user (``on_message``).
"""

from __future__ import annotations

import ctypes
import difflib
import functools
import math
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn
from xml.etree import ElementTree as ET

import numpy as np
from fmpy import read_model_description
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)

from component_api.component import Component, InputCopies, NativeStep
from component_api.errors import CosimError, ScenarioError, one_line
from fmu_runtime.build import VENDOR_TOOL
from fmu_runtime.extract import extract_cached
from orchestrator.cosim import fmu_step

if TYPE_CHECKING:
    from fmpy.model_description import ModelDescription, ScalarVariable

FMI2_WARNING = 1
_libc = ctypes.CDLL(None)
_libc.calloc.restype = ctypes.c_void_p
_libc.calloc.argtypes = [ctypes.c_size_t, ctypes.c_size_t]
_libc.free.argtypes = [ctypes.c_void_p]
_STATUS_NAMES = {0: "ok", 1: "warning", 2: "discard", 3: "error", 4: "fatal", 5: "pending"}

Messenger = Callable[[str, int, str], None]  # (component, status, text)


# ctypes: FMPy's FMI functions are ctypes function pointers, which the type checker knows
# only as callables; the two helpers below take them as Any and give back what is typed.
def _address(function: Any) -> int:
    """The address of a ctypes function pointer."""
    address = ctypes.cast(function, ctypes.c_void_p).value
    if address is None:
        raise ValueError("a null FMI function pointer")
    return address


def _lean(function: Any) -> Callable[..., int]:
    """``function`` (a ctypes function of FMPy's) without its argument prototype: called with
    ctypes objects only, nothing is converted, and a call costs 0.35 us instead of 0.73."""
    return ctypes.CFUNCTYPE(ctypes.c_int)(_address(function))


def _file_stamp(path: Path) -> tuple[int, int]:
    stat = path.stat()
    return stat.st_mtime_ns, stat.st_size


@functools.lru_cache(maxsize=16)
def _model_description(path: str, mtime_ns: int, size: int) -> ModelDescription:
    """An FMU's model description, read once per file version (a sweep builds its components for
    every run; each FmuComponent only reads it)."""
    return read_model_description(path)


@functools.lru_cache(maxsize=16)
def _string_choices(path: str, mtime_ns: int, size: int) -> dict[str, tuple[str, ...]]:
    """String parameter -> its allowed values, from the FMU's vendor annotation (our FMUs write
    one, fmu_runtime.build.VENDOR_TOOL; another FMU has none: its strings are its to check)."""
    try:
        with zipfile.ZipFile(path) as archive:
            root = ET.fromstring(archive.read("modelDescription.xml"))
    except (OSError, KeyError, zipfile.BadZipFile, ET.ParseError):
        return {}
    return {
        str(node.get("variable")): tuple(str(node.get("values", "")).split())
        for tool in root.iter("Tool")
        if tool.get("name") == VENDOR_TOOL
        for node in tool.iter("Choices")
    }


def _geometry_problems(name_or_path: str) -> list[str]:
    from wdpr.errors import ParameterError
    from wdpr.geometry import load_geometry

    try:
        load_geometry(name_or_path)
    except ParameterError as exc:
        return exc.problems
    return []


def parameter_problem(
    var: ScalarVariable, value: Any, choices: tuple[str, ...] | None = None
) -> str:
    """Why ``value`` cannot be set to the model variable ``var`` (type, declared range, the
    values a String parameter takes), or ''."""
    kind = var.type
    if kind == "String":
        if not isinstance(value, str):
            return "must be a string"
        return "" if not choices or value in choices else f"is not one of {list(choices)}"
    if kind == "Boolean":
        return "" if isinstance(value, bool) else "must be true or false"
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return f"must be {'an integer' if kind == 'Integer' else 'a number'}"
    if kind == "Integer" and not float(value).is_integer():
        return "must be an integer"
    if not math.isfinite(float(value)):
        return "must be finite"
    low = float(var.min) if var.min is not None else -math.inf
    high = float(var.max) if var.max is not None else math.inf
    if not low <= float(value) <= high:
        return f"is outside the allowed range [{var.min}, {var.max}]" + (
            f" {var.unit}" if getattr(var, "unit", None) else ""
        )
    return ""


class FmuComponent(Component):
    kind = "fmu"
    OPTIONS = frozenset({"fmu", "parameters"})

    def __init__(
        self, name: str, path: Path, parameters: dict[str, Any], on_message: Messenger | None = None
    ) -> None:
        self.name, self.path = name, Path(path)
        stamp = (str(self.path.resolve()), *_file_stamp(self.path))
        try:
            self.md = _model_description(*stamp)
        except Exception as exc:  # FMPy's reader: a zip that is not an FMU, an invalid description
            raise ScenarioError(
                [f"components.{name}: {path} is not an FMU FMPy can load: {one_line(exc)}"]
            ) from exc
        self.choices = _string_choices(*stamp)
        self.variables = {v.name: v for v in self.md.modelVariables}
        self.inputs = [v.name for v in self.md.modelVariables if v.causality == "input"]
        self.outputs = [v.name for v in self.md.modelVariables if v.causality == "output"]
        self.parameters = dict(parameters)
        self.on_message = on_message
        self.messages: list[tuple[int, str]] = []
        self._check_parameters()
        self.in_values = np.zeros(len(self.inputs))
        self.out_values = np.zeros(len(self.outputs))
        bad = [n for n in self.inputs if self.variables[n].type != "Real"]
        if bad:
            raise ScenarioError(
                [f"components.{name}: inputs {bad} are not Real; only Real inputs can be connected"]
            )
        self._in_vr = (ctypes.c_uint * len(self.inputs))(
            *[self.variables[n].valueReference for n in self.inputs]
        )
        self._in_ptr = self.in_values.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        self._groups = {}  # kind -> (output positions, value references)
        for kind in ("Real", "Integer", "Boolean"):
            idx = np.array(
                [i for i, n in enumerate(self.outputs) if self.variables[n].type == kind],
                dtype=np.int64,
            )
            if len(idx):
                vrs = (ctypes.c_uint * len(idx))(
                    *[self.variables[self.outputs[i]].valueReference for i in idx]
                )
                self._groups[kind] = (idx, vrs)
        self._fmu: FMU2Slave | None = None
        self._native_step: Callable | None = None
        # (input view, source view): see take_input_copies
        self._input_copies: tuple[tuple[np.ndarray, np.ndarray], ...] = ()
        self.time_s = 0.0
        # the geometry variant this FMU runs (its ``geometry`` parameter), if it has one
        self.geometry = (
            str(self.parameters.get("geometry", self.variables["geometry"].start))
            if "geometry" in self.variables
            else None
        )

    def _check_parameters(self) -> None:
        """Every parameter a scenario gives: one the FMU has, of its type, within its declared
        range (what the model description says; the FMU checks the rest when it initialises)."""
        known = [n for n, v in self.variables.items() if v.causality == "parameter"]
        problems = []
        for n, value in self.parameters.items():
            if n not in known:
                close = difflib.get_close_matches(n, known, 1)
                problems.append(
                    f"components.{self.name}.parameters: {n!r} is not a parameter of {self.md.modelName}"
                    + (f" (did you mean {close[0]!r}?)" if close else "")
                )
                continue
            problem = parameter_problem(self.variables[n], value, self.choices.get(n))
            if problem:
                problems.append(f"components.{self.name}.parameters.{n} = {value!r} {problem}")
            elif n == "geometry" and self.choices and isinstance(value, str):
                # one of our FMUs (it carries our annotation): it loads its geometry with
                # wdpr.geometry, as this check does, so a geometry it would refuse is refused now
                problems += [
                    f"components.{self.name}.parameters.geometry: {p}"
                    for p in _geometry_problems(value)
                ]
        if problems:
            raise ScenarioError(problems)

    def _log(self, env: Any, instance: Any, status: int, category: bytes, message: bytes) -> None:
        text = (message or b"").decode(errors="replace")
        self.messages.append((status, text))
        if self.on_message:
            self.on_message(self.name, status, text)

    def _check(self, status: int, function: str) -> None:
        if status > FMI2_WARNING:
            errors = [m for s, m in self.messages[-5:] if s > FMI2_WARNING] or [
                "(no message logged)"
            ]
            raise CosimError(
                self.name,
                function,
                self.time_s,
                f"status {_STATUS_NAMES.get(status, status)}: " + " | ".join(errors),
            )

    def initialize(self, start_time_s: float) -> None:
        folder = extract_cached(self.path)
        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = fmi2CallbackLoggerTYPE(self._log)
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(_libc.calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(_libc.free)
        self._fmu = FMU2Slave(
            guid=self.md.guid,
            unzipDirectory=str(folder),
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName=self.name,
        )
        self.time_s = start_time_s
        try:
            self._fmu.instantiate(callbacks=self._callbacks)
        except Exception as exc:
            raise CosimError(
                self.name,
                "fmi2Instantiate",
                start_time_s,
                " | ".join(m for _, m in self.messages) or str(exc),
            ) from exc
        dll, c = self._fmu.dll, self._fmu.component
        self._dll, self._c = dll, c
        self._c_object = ctypes.c_void_p(c)  # the lean calls convert nothing, so not a Python int
        self._set_inputs = _lean(dll.fmi2SetReal) if self.inputs else None
        self._n_inputs = ctypes.c_size_t(len(self.inputs))
        self._do_step = _lean(dll.fmi2DoStep)
        self._step_s = (0.0, ctypes.c_double(0.0))  # the last step size and its ctypes double
        self._new_step = ctypes.c_int(1)  # fmi2True: noSetFMUStatePriorToCurrentPoint
        getters = {
            "Real": dll.fmi2GetReal,
            "Integer": dll.fmi2GetInteger,
            "Boolean": dll.fmi2GetBoolean,
        }
        # (getter, count, references, where it writes, None or its (index, out_values position)s)
        self._reads: list[tuple[Any, ...]] = []
        for kind, (idx, vrs) in self._groups.items():
            consecutive = np.array_equal(idx, idx[0] + np.arange(len(idx)))
            if kind == "Real" and consecutive:  # read straight into out_values
                target = ctypes.cast(
                    self.out_values.ctypes.data + 8 * int(idx[0]), ctypes.POINTER(ctypes.c_double)
                )
                self._reads.append(
                    (_lean(getters[kind]), ctypes.c_size_t(len(idx)), vrs, target, None)
                )
            else:  # Integer and Boolean values (few), or Reals out of order: copied one by one
                values = ((ctypes.c_double if kind == "Real" else ctypes.c_int) * len(idx))()
                self._reads.append(
                    (
                        _lean(getters[kind]),
                        ctypes.c_size_t(len(idx)),
                        vrs,
                        values,
                        tuple(enumerate(idx.tolist())),
                    )
                )
        self._native_step = self._plan_native_step()
        self._check(dll.fmi2SetupExperiment(c, 0, 0.0, start_time_s, 0, 0.0), "fmi2SetupExperiment")
        for name, value in self.parameters.items():
            self._set_parameter(name, value)
        self._check(dll.fmi2EnterInitializationMode(c), "fmi2EnterInitializationMode")
        self._check(dll.fmi2ExitInitializationMode(c), "fmi2ExitInitializationMode")
        self._read_outputs("fmi2Get* after initialization")

    def take_input_copies(self, copies: InputCopies) -> bool:
        """The master's copies of the links that feed this FMU, (view of in_values, view of a
        source's outputs) pairs of float64 views that stay valid for the run: made at the start of
        each advance, by the compiled step when there is one (one Python copy less a link)."""
        for dst, src in copies:
            if not fmu_step.copies_as_one_run(dst, src):
                raise ValueError(
                    f"{self.name}: an input copy needs two contiguous float64 runs of one length; "
                    f"got inputs {fmu_step.described(dst)} from source {fmu_step.described(src)}"
                )
        self._input_copies = tuple(copies)
        if self._fmu is not None:  # already initialised: plan the step again with them
            self._native_step = self._plan_native_step()
        return True

    def native_step(self) -> NativeStep | None:
        """The compiled step's plan, for the master's compiled loop (None: no compiled step)."""
        if self._native_step is None:
            return None
        return NativeStep(
            NativeStep.FMU_PLAN, ctypes.addressof(self._plan), 0, self._plan_keep, self._failed
        )

    def _failed(self, t: float, status: int, call: int) -> NoReturn:
        """The compiled loop's step at t failed in the FMU's call ``call`` (fmu_step.CALLS)."""
        self.time_s = t
        self._check(status, fmu_step.CALLS[call])
        raise AssertionError(f"{self.name}: status {status} is not a failure")

    def _plan_native_step(self) -> Callable | None:
        """The compiled step (``fmu_step.c``) with its plan of this instance's calls, or None
        (no compiler): the FMU's own functions, value references and arrays, made once."""
        step = fmu_step.load()
        if step is None:
            return None
        address = _address

        dll = self._dll
        plan = fmu_step.StepPlan(
            set_real=address(dll.fmi2SetReal),
            do_step=address(dll.fmi2DoStep),
            get_real=address(dll.fmi2GetReal),
            get_integer=address(dll.fmi2GetInteger),
            get_boolean=address(dll.fmi2GetBoolean),
            component=self._c,
            n_inputs=len(self.inputs),
            input_vr=ctypes.addressof(self._in_vr),
            inputs=self.in_values.ctypes.data,
            out_values=self.out_values.ctypes.data,
        )
        copies = fmu_step.copy_array(self._input_copies)
        plan.n_copies, plan.copies = len(self._input_copies), ctypes.addressof(copies)
        keep = [plan, copies, self._input_copies]
        for kind, field in (("Real", "real"), ("Integer", "integer"), ("Boolean", "boolean")):
            if kind in self._groups:
                idx, vrs = self._groups[kind]
                buffer = ((ctypes.c_double if kind == "Real" else ctypes.c_int) * len(idx))()
                positions = np.ascontiguousarray(idx, dtype=np.uintp)
                setattr(
                    plan,
                    field,
                    fmu_step.Outputs(
                        len(idx),
                        ctypes.addressof(vrs),
                        ctypes.addressof(buffer),
                        positions.ctypes.data,
                    ),
                )
                keep += [buffer, positions]
        self._plan, self._plan_pointer, self._plan_keep = plan, ctypes.pointer(plan), keep
        return step

    def _set_parameter(self, name: str, value: Any) -> None:
        var = self.variables[name]
        vr = (ctypes.c_uint * 1)(var.valueReference)
        if var.type == "String":
            status = self._dll.fmi2SetString(
                self._c, vr, 1, (ctypes.c_char_p * 1)(str(value).encode())
            )
        elif var.type == "Boolean":
            status = self._dll.fmi2SetBoolean(self._c, vr, 1, (ctypes.c_int * 1)(int(bool(value))))
        elif var.type == "Integer":
            status = self._dll.fmi2SetInteger(self._c, vr, 1, (ctypes.c_int * 1)(int(value)))
        else:
            status = self._dll.fmi2SetReal(self._c, vr, 1, (ctypes.c_double * 1)(float(value)))
        self._check(status, f"fmi2Set{var.type}({name} = {value!r})")

    def _read_outputs(self, function: str) -> None:
        c, out = self._c_object, self.out_values
        for getter, n, vrs, target, copies in self._reads:
            status = getter(c, vrs, n, target)
            if status:
                self._check(status, function)
            if copies is not None:
                for i, position in copies:
                    out[position] = target[i]

    def advance(self, t: float, h: float) -> None:
        if self._native_step is not None:
            plan = self._plan
            plan.t, plan.h = t, h
            status = self._native_step(self._plan_pointer)
            if status:
                self._check(status, fmu_step.CALLS[plan.failed])
            self.time_s = t + h
            return
        for dst, src in self._input_copies:
            dst[...] = src
        c = self._c_object
        if self._set_inputs is not None:
            status = self._set_inputs(c, self._in_vr, self._n_inputs, self._in_ptr)
            if status:
                self._check(status, "fmi2SetReal")
        if h != self._step_s[0]:
            self._step_s = (h, ctypes.c_double(h))
        status = self._do_step(c, ctypes.c_double(t), self._step_s[1], self._new_step)
        if status:
            self._check(status, "fmi2DoStep")
        self.time_s = t + h
        self._read_outputs("fmi2GetReal")

    def terminate(self) -> None:
        if self._fmu is not None and not hasattr(self, "_dll"):  # fmi2Instantiate failed
            self._fmu = None
        if self._fmu is not None:
            self._dll.fmi2Terminate(self._c)
            self._fmu.freeInstance()
            self._fmu = None
