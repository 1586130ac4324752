"""The FMU state calls of the slave base (fmu_runtime.slave_base.ArraySlave): a state is every
value, the clock, the phase and the model's own arrays (fmu_runtime.fmu_state: the bytes and
their checks). fmi2SetFMUstate checks a state whole before it changes anything, applies it, and
if applying fails (a geometry the state names that does not load, say) puts the instance back
as it was: a refused state changes nothing."""

from __future__ import annotations

from typing import Any

import numpy as np

from fmu_runtime.errors import FmiCallError
from fmu_runtime.fmu_state import decode_state, encode_state, state_problems
from fmu_runtime.phase import STATE_PHASES, Phase
from fmu_runtime.variables import NUMPY_TYPES, VarType


class FmuStateCalls:
    """fmi2GetFMUstate and fmi2SetFMUstate over the slave's values (a mixin of ArraySlave, which
    owns what is declared here), and the two hooks a slave gives for its own arrays."""

    values: dict[VarType, Any]
    phase: Phase
    modelName: str
    time_s: float

    # ---- hooks ----------------------------------------------------------------------------
    def model_state(self) -> dict[str, np.ndarray]:
        """Everything beyond the variable values that the future depends on."""
        return {}

    def load_model_state(self, arrays: dict[str, np.ndarray]) -> None:
        """Take a state's ``model_state`` arrays (the values, clock and phase are set first)."""

    # ---- the calls ------------------------------------------------------------------------
    def get_fmu_state(self) -> bytes:
        if self.phase == Phase.instantiated:
            raise FmiCallError("fmi2GetFMUstate: not allowed before fmi2EnterInitializationMode")
        return self._state_bytes()

    def _state_bytes(self) -> bytes:
        arrays = {f"values.{t.value}": self.values[t] for t in NUMPY_TYPES}
        arrays.update(
            {f"model.{k}": np.asarray(v, dtype=np.float64) for k, v in self.model_state().items()}
        )
        header = {
            "model": self.modelName,
            "time_s": self.time_s,
            "phase": self.phase.value,
            "strings": self.values[VarType.string],
        }
        return encode_state(header, arrays)

    def set_fmu_state(self, state: bytes) -> None:
        header, arrays = self._parse_state(state)
        before = self._state_bytes()
        try:
            self._apply_state(header, arrays)
        except Exception as exc:
            self._apply_state(*self._parse_state(before))
            detail = str(exc) if isinstance(exc, FmiCallError) else f"{type(exc).__name__}: {exc}"
            raise FmiCallError(
                f"fmi2SetFMUstate: the state does not load ({detail}); the instance is as it was"
            ) from exc

    def _parse_state(self, state: bytes) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        """(header, arrays) of a state this FMU wrote, or FmiCallError naming what is wrong."""
        what = f"fmi2SetFMUstate: not a state of this {self.modelName}"
        header, arrays, problems = decode_state(state, what)
        problems += state_problems(
            header,
            arrays,
            self.modelName,
            STATE_PHASES,
            len(self.values[VarType.string]),
            {f"values.{t.value}": self.values[t] for t in NUMPY_TYPES},
        )
        if problems:
            raise FmiCallError(f"{what}: " + "; ".join(problems))
        return header, arrays

    def _apply_state(self, header: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
        for t in NUMPY_TYPES:
            self.values[t][:] = arrays[f"values.{t.value}"]
        self.values[VarType.string] = list(header["strings"])
        self.time_s = float(header["time_s"])
        self.phase = Phase(header["phase"])
        self.load_model_state({k[6:]: v for k, v in arrays.items() if k.startswith("model.")})
