"""A table-driven FMI 2.0 co-simulation slave on top of pythonfmu's ``Fmi2Slave``.

Subclasses give ``VARIABLES`` (a list of :class:`Var`) and implement four hooks:
``initialize()`` (parameters are final: build the model), ``step(t, h)`` (advance),
``model_state()`` / ``load_model_state(arrays)`` (everything beyond the variable values that the
future depends on; the FMU state's calls are fmu_runtime.state_calls); optionally ``native`` (an
attribute) and ``finish_step(t, h)``: the same step as compiled code that the C layer runs
without Python (fmu_runtime.native). This base class owns the values, the checks and the call
sequence, so that a slave is only the glue between the table and the ``wdpr`` core.

Values live in one numpy array per FMI type, indexed by a dense position; value references are
the table positions. The arrays are made once per instance (``__init__``, so also by reset) and
only ever written in place: the C layer's fast path (pyfmi2_plans.c) reads and writes them
directly. The C layer (pyfmi2.c) calls the methods below and turns :class:`FmiCallError` into
fmi2Error.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
from pythonfmu import Fmi2Slave
from pythonfmu.enums import Fmi2Causality, Fmi2Initial, Fmi2Status, Fmi2Variability
from pythonfmu.variables import Boolean, Integer, Real, String

from fmu_runtime.errors import FmiCallError
from fmu_runtime.native import ArgumentTable, native_steps_enabled
from fmu_runtime.phase import Phase
from fmu_runtime.state_calls import FmuStateCalls
from fmu_runtime.variables import NUMPY_TYPES, Causality, Var, VarType

__all__ = ["MAX_STEP_S", "TIME_TOLERANCE_S", "ArraySlave", "Phase"]

if TYPE_CHECKING:
    from wdpr.geometry import Geometry
    from wdpr.params import PhysicalParams

TIME_TOLERANCE_S = 1e-9  # currentCommunicationPoint may differ from the FMU's time by this much
# The largest communicationStepSize fmi2DoStep takes. The plant integrates with fixed sub-steps
# of 0.25 ms or less, so a step of h costs h / 0.25 ms of them: 1 s is 4,000 (tens of ms); 1e5 s
# would not return for minutes. The paper's steps are 0.5-1 ms.
MAX_STEP_S = 1.0


_PY_VAR = {
    VarType.real: Real,
    VarType.integer: Integer,
    VarType.boolean: Boolean,
    VarType.string: String,
}
_CAUSALITY = {
    Causality.parameter: Fmi2Causality.parameter,
    Causality.input: Fmi2Causality.input,
    Causality.output: Fmi2Causality.output,
}
# "Real" -> VarType.real, without Enum's slower call on the hot path
_BY_VALUE = {t.value: t for t in VarType}


class ArraySlave(FmuStateCalls, Fmi2Slave):
    VARIABLES: ClassVar[list[Var]] = []
    # (address of the compiled step, its argument table), set by a subclass once its arrays are
    # bound, or None: every step in Python. The step must do what ``step`` does, and leave to
    # ``finish_step`` what needs Python.
    native: tuple[int, ArgumentTable] | None = None
    # a step starts at the importer's currentCommunicationPoint (within the time tolerance),
    # not at the clock's sum of step sizes (fmu_runtime.sampled)
    steps_at_communication_point: ClassVar[bool] = False

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.table = list(self.VARIABLES)
        self.position: dict[str, int] = {v.name: vr for vr, v in enumerate(self.table)}
        self._dense: list[tuple[VarType, int]] = []
        counts = dict.fromkeys(VarType, 0)
        for v in self.table:
            self._dense.append((v.type, counts[v.type]))
            counts[v.type] += 1
        self.values: dict[VarType, Any] = {
            t: (np.zeros(counts[t], dtype=NUMPY_TYPES[t]) if t in NUMPY_TYPES else [""] * counts[t])
            for t in VarType
        }
        self._start_values()
        self.phase = Phase.instantiated
        # [the FMU's time, s]: an array, so that compiled steps advance it too
        self._clock = np.zeros(1)
        self._plans: dict[tuple[int, VarType], tuple] = {}
        self._views: dict[str, np.ndarray] = {}
        for vr, v in enumerate(self.table):
            kind, i = self._dense[vr]
            variability = (
                Fmi2Variability.fixed
                if v.causality == Causality.parameter
                else (
                    Fmi2Variability.continuous
                    if v.type == VarType.real
                    else Fmi2Variability.discrete
                )
            )
            initial = Fmi2Initial.exact if v.causality == Causality.parameter else None
            self.register_variable(
                _PY_VAR[kind](
                    v.name,
                    causality=_CAUSALITY[v.causality],
                    variability=variability,
                    initial=initial,
                    description=v.description or None,
                    getter=self._getter(kind, i),
                    setter=lambda _v: None,
                ),
                nested=False,
            )

    def to_xml(self, model_options: dict | None = None) -> Any:
        """pythonfmu reads start values through get_*; allow that while describing the model."""
        saved, self.phase = self.phase, Phase.initialization
        try:
            return super().to_xml(model_options or {})
        finally:
            self.phase = saved

    # ---- helpers for subclasses -----------------------------------------------------------
    def view(self, prefix: str) -> np.ndarray:
        """The Real values of ``prefix[1..n]`` as a writable numpy view (made once, then cached)."""
        cached = self._views.get(prefix)
        if cached is None:
            first = self._dense[self.position[f"{prefix}[1]"]][1]
            n = sum(1 for v in self.table if v.name.startswith(f"{prefix}["))
            cached = self._views[prefix] = self.values[VarType.real][first : first + n]
        return cached

    def value(self, name: str) -> Any:
        kind, i = self._dense[self.position[name]]
        return self.values[kind][i]

    def set_output(self, name: str, value: Any) -> None:
        kind, i = self._dense[self.position[name]]
        self.values[kind][i] = value

    def warn(self, message: str) -> None:
        self.log(message, Fmi2Status.warning)

    def core_inputs(
        self, overrides: dict[str, str], problems: list[str]
    ) -> tuple[Geometry, PhysicalParams] | tuple[None, None]:
        """(Geometry, PhysicalParams) from the ``geometry`` parameter and the parameters mapped by
        ``overrides`` (FMU name -> parameter-file key); problems are appended, (None, None) then."""
        from wdpr.errors import WdprError
        from wdpr.geometry import load_geometry
        from wdpr.params import load_physical_params, with_overrides

        try:
            return (
                load_geometry(self.value("geometry")),
                with_overrides(
                    load_physical_params(),
                    {key: float(self.value(n)) for n, key in overrides.items()},
                ),
            )
        except WdprError as exc:
            problems.append(str(exc))
            return None, None

    @staticmethod
    def refuse(problems: list[str]) -> None:
        if problems:
            raise FmiCallError("fmi2ExitInitializationMode: " + "; ".join(problems))

    @property
    def time_s(self) -> float:
        return float(self._clock[0])

    @time_s.setter
    def time_s(self, value: float) -> None:
        self._clock[0] = value

    # ---- hooks ----------------------------------------------------------------------------
    def initialize(self) -> None:
        raise NotImplementedError

    def step(self, t: float, h: float) -> None:
        raise NotImplementedError

    def finish_step(self, t: float, h: float) -> None:
        """Complete a compiled step that returned FINISH_IN_PYTHON (log, or raise)."""

    # ---- FMI calls, in the order an importer makes them -----------------------------------
    def setup_experiment(
        self, start_time: float, stop_time: float | None = None, tolerance: float | None = None
    ) -> None:
        self._require(Phase.instantiated, "fmi2SetupExperiment")
        if not math.isfinite(start_time):
            raise FmiCallError(f"fmi2SetupExperiment: startTime = {start_time} is not finite")
        self.time_s = float(start_time)

    def enter_initialization_mode(self) -> None:
        self._require(Phase.instantiated, "fmi2EnterInitializationMode")
        self.phase = Phase.initialization

    def exit_initialization_mode(self) -> None:
        self._require(Phase.initialization, "fmi2ExitInitializationMode")
        self.initialize()
        self.phase = Phase.stepping

    def do_step(self, current_time: float, step_size: float) -> bool:
        self._require(Phase.stepping, "fmi2DoStep")
        if not (math.isfinite(step_size) and 0.0 < step_size <= MAX_STEP_S):
            raise FmiCallError(
                f"fmi2DoStep: communicationStepSize = {step_size} must be in (0, {MAX_STEP_S:g}] s"
            )
        if not math.isfinite(current_time) or abs(
            current_time - self.time_s
        ) > TIME_TOLERANCE_S * max(1.0, abs(self.time_s)):
            raise FmiCallError(
                f"fmi2DoStep: currentCommunicationPoint = {current_time!r} does not match the "
                f"FMU's time {self.time_s!r} (tolerance {TIME_TOLERANCE_S:g} s)"
            )
        start = float(current_time) if self.steps_at_communication_point else self.time_s
        self.step(start, float(step_size))
        self.time_s = start + float(step_size)
        return True

    def step_plan(self) -> tuple[int, Any, int, np.ndarray, float, float, bool] | None:
        """For the C layer (pyfmi2_step.c): (address of the compiled step, the table object to
        hold, the table's address, the clock array, the time tolerance, the largest step,
        whether a step starts at currentCommunicationPoint), or None when doStep must come
        here. Asked again after every life-cycle call, like the value plans."""
        if self.phase != Phase.stepping or not native_steps_enabled():
            return None
        if self.native is None:
            return None
        address, table = self.native
        return (
            address,
            table,
            table.address,
            self._clock,
            TIME_TOLERANCE_S,
            MAX_STEP_S,
            self.steps_at_communication_point,
        )

    def finish_native_step(self, current_time: float, step_size: float, code: int) -> None:
        """For the C layer: the compiled step at ``current_time`` returned ``code`` (see
        fmu_runtime.native); finish it here, then advance the clock."""
        if code == 0:
            raise FmiCallError(
                f"fmi2DoStep: the compiled step raised an exception at t = {current_time:.6f} s "
                f"(printed on standard error); the state may be partly advanced"
            )
        self.finish_step(current_time, step_size)
        self.time_s = current_time + step_size

    def terminate(self) -> None:
        self._require((Phase.stepping, Phase.initialization), "fmi2Terminate")
        self.phase = Phase.terminated

    def reset(self) -> None:
        """fmi2Reset: back to the state after fmi2Instantiate, start values included."""
        # the same initialiser again, on this instance (pythonfmu's slaves take these two)
        type(self).__init__(self, instance_name=self.instance_name, resources=self.resources)

    # ---- get / set ------------------------------------------------------------------------
    def _lookup(self, vr: int, kind: VarType, function: str) -> int:
        if not isinstance(vr, int) or not 0 <= vr < len(self.table):
            raise FmiCallError(
                f"{function}: value reference {vr} is not a variable of {self.modelName} "
                f"(valid 0..{len(self.table) - 1})"
            )
        actual, i = self._dense[vr]
        if actual != kind:
            raise FmiCallError(
                f"{function}: {self.table[vr].name} (value reference {vr}) is {actual.value}, "
                f"not {kind.value}"
            )
        return i

    def _get(self, vrs: Sequence[int], kind: VarType) -> list:
        if self.phase == Phase.instantiated:
            raise FmiCallError(
                f"fmi2Get{kind.value}: not allowed before fmi2EnterInitializationMode"
            )
        store = self.values[kind]
        return (
            [store[self._lookup(vr, kind, f"fmi2Get{kind.value}")] for vr in vrs]
            if kind == VarType.string
            else store[[self._lookup(vr, kind, f"fmi2Get{kind.value}") for vr in vrs]].tolist()
        )

    def _set(self, vrs: Sequence[int], values: Sequence[Any], kind: VarType) -> None:
        function = f"fmi2Set{kind.value}"
        checked = []
        # check all first: a rejected call changes nothing
        for vr, value in zip(vrs, values, strict=True):
            i = self._lookup(vr, kind, function)
            var = self.table[vr]
            if var.causality == Causality.output:
                raise FmiCallError(f"{function}: {var.name} is an output and cannot be set")
            if var.causality == Causality.parameter and self.phase not in (
                Phase.instantiated,
                Phase.initialization,
            ):
                raise FmiCallError(
                    f"{function}: {var.name} is a fixed parameter, settable only before "
                    f"fmi2ExitInitializationMode (now: {self.phase.value})"
                )
            if self.phase == Phase.terminated:
                raise FmiCallError(f"{function}: not allowed after fmi2Terminate")
            checked.append((i, self._check_value(var, value, function)))
        for i, value in checked:
            self.values[kind][i] = value

    @staticmethod
    def _check_value(var: Var, value: Any, function: str) -> Any:
        if var.type == VarType.string:
            return str(value)
        if var.type == VarType.real:
            value = float(value)
            if not math.isfinite(value):
                raise FmiCallError(f"{function}: {var.name} = {value} is not finite")
        low = -math.inf if var.min is None else var.min
        high = math.inf if var.max is None else var.max
        if not low <= value <= high:
            unit = f" {var.unit}" if var.unit else ""
            raise FmiCallError(
                f"{function}: {var.name} = {value!r} is out of range; allowed [{low:g}, {high:g}]{unit}"
            )
        return value

    def _planned_values(self, vrs: Sequence[int], kind: VarType) -> np.ndarray | None:
        """The values of a cached plan (the fast path), or None when the checked path must run."""
        plan = self._plan(vrs, kind)
        return (
            self.values[kind][plan[0]]
            if plan is not None and self.phase != Phase.instantiated
            else None
        )

    def _fast_get(self, vrs: Sequence[int], kind: VarType) -> list[Any]:
        values = self._planned_values(vrs, kind)
        return values.tolist() if values is not None else self._get(vrs, kind)

    def get_real(self, vrs: Sequence[int]) -> list[float]:
        return self._fast_get(vrs, VarType.real)

    def get_integer(self, vrs: Sequence[int]) -> list[int]:
        return self._fast_get(vrs, VarType.integer)

    def get_boolean(self, vrs: Sequence[int]) -> list[bool]:
        return self._fast_get(vrs, VarType.boolean)

    def get_raw(self, vrs: Sequence[int], kind: str) -> bytes | list[Any]:
        """For the C layer (``kind`` "Real", "Integer" or "Boolean"): the values as its raw array's
        bytes (fmi2Real float64, fmi2Integer and fmi2Boolean int32), or, when the fast path does
        not apply, a list (or the checks' error)."""
        kind = _BY_VALUE[kind]
        values = self._planned_values(vrs, kind)
        if values is None:
            return self._get(vrs, kind)
        return values.tobytes() if kind == VarType.real else values.astype(np.int32).tobytes()

    def get_string(self, vrs: Sequence[int]) -> list[str]:
        return self._get(vrs, VarType.string)

    def raw_plan(
        self, vrs: Sequence[int], kind: str, direction: int
    ) -> tuple[np.ndarray, bytes, bytes, bytes] | None:
        """For the C layer's fast path (pyfmi2_plans.c): (value array, dense positions as int64
        bytes, low and high as float64 bytes) for reading (``direction`` 0) or setting (1) these
        references in the current phase, or None when every such call must run the checks here.
        The C layer asks again after every life-cycle call, so the answer may depend on the phase;
        it must not depend on anything a get, a set or a step can change. Sets: Real only."""
        kind = _BY_VALUE[kind]
        plan = self._plan(vrs, kind)
        if plan is None:
            return None
        index, low, high, allowed = plan
        if direction == 0:
            return (
                None
                if self.phase == Phase.instantiated
                else (self.values[kind], index.tobytes(), b"", b"")
            )
        if kind != VarType.real or self.phase not in allowed:
            return None
        return self.values[kind], index.tobytes(), low.tobytes(), high.tobytes()

    def set_real(self, vrs: Sequence[int], values: Sequence[Any]) -> None:
        """``values``: the C layer's raw float64 bytes, or any sequence of numbers."""
        x = (
            np.frombuffer(values, dtype=np.float64)
            if isinstance(values, bytes)
            else np.asarray(values, dtype=np.float64)
        )
        plan = self._plan(vrs)
        if plan is not None:
            index, low, high, allowed = plan
            if (
                self.phase in allowed
                and x.shape == index.shape
                and np.all(np.isfinite(x) & (x >= low) & (x <= high))
            ):
                self.values[VarType.real][index] = x
                return
        # slow path: the same checks, one by one, with messages
        self._set(vrs, x.tolist(), VarType.real)

    def _plan(self, vrs: Sequence[int], kind: VarType = VarType.real) -> Any:
        """Cached (dense index, low, high, phases that may set) for a list of references of one type.

        The C layer passes the same list object for repeated identical calls, so the checks that
        depend only on the references run once. None when the fast path does not apply.
        """
        entry = self._plans.get((id(vrs), kind))
        if entry is not None and entry[0] is vrs:
            return entry[1]
        plan = None
        if all(
            isinstance(vr, int) and 0 <= vr < len(self.table) and self._dense[vr][0] == kind
            for vr in vrs
        ):
            vars_ = [self.table[vr] for vr in vrs]
            low = np.array([-math.inf if v.min is None else v.min for v in vars_])
            high = np.array([math.inf if v.max is None else v.max for v in vars_])
            causes = {v.causality for v in vars_}
            allowed = (
                ()
                if Causality.output in causes
                else (
                    (Phase.instantiated, Phase.initialization)
                    if Causality.parameter in causes
                    else (Phase.instantiated, Phase.initialization, Phase.stepping)
                )
            )
            plan = (
                np.array([self._dense[vr][1] for vr in vrs], dtype=np.int64),
                low,
                high,
                allowed,
            )
        if len(self._plans) > 16:
            self._plans.clear()
        self._plans[(id(vrs), kind)] = (vrs, plan)
        return plan

    def set_integer(self, vrs: Sequence[int], values: Sequence[Any]) -> None:
        self._set(vrs, values, VarType.integer)

    def set_boolean(self, vrs: Sequence[int], values: Sequence[Any]) -> None:
        self._set(vrs, values, VarType.boolean)

    def set_string(self, vrs: Sequence[int], values: Sequence[Any]) -> None:
        self._set(vrs, values, VarType.string)

    # ---- plumbing -------------------------------------------------------------------------
    def drain_log(self) -> list[tuple[int, str, str]]:
        """Messages queued since the last call, as (status, category, text), for the C layer
        (which calls this only when ``log_queue`` is not empty)."""
        out = [(int(m.status), m.category, m.msg) for m in self.log_queue]
        self.log_queue.clear()
        return out

    def _require(self, allowed: Phase | tuple[Phase, ...], function: str) -> None:
        phases = allowed if isinstance(allowed, tuple) else (allowed,)
        if self.phase not in phases:
            raise FmiCallError(
                f"{function}: not allowed in {self.phase.value} (allowed in: "
                f"{', '.join(p.value for p in phases)})"
            )

    def _getter(self, kind: VarType, i: int) -> Callable[[], Any]:
        return lambda: self.values[kind][i]

    def _start_values(self) -> None:
        for vr, v in enumerate(self.table):
            kind, i = self._dense[vr]
            if v.start is not None:
                self.values[kind][i] = v.start
