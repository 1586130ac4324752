"""A small FMPy-based importer for the conformance tests: real FMUs, real FMI calls, captured logs."""

from __future__ import annotations

import ctypes
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from fmpy import read_model_description
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)

from fmu_runtime.extract import extract_cached

_libc = ctypes.CDLL(None)
_libc.calloc.restype = ctypes.c_void_p
_libc.calloc.argtypes = [ctypes.c_size_t, ctypes.c_size_t]
_libc.free.argtypes = [ctypes.c_void_p]


@dataclass
class Loaded:
    """One instance of an FMU, with every message its logger callback received."""

    path: Path
    name: str = "instance"
    messages: list[tuple[int, str, str]] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.md = read_model_description(str(self.path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.variables = {v.name: v for v in self.md.modelVariables}
        self.folder = extract_cached(self.path)

        def log(env, instance, status, category, message):
            self.messages.append((status, (category or b"").decode(), (message or b"").decode()))

        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = fmi2CallbackLoggerTYPE(log)
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(_libc.calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(_libc.free)
        self.fmu = FMU2Slave(
            guid=self.md.guid,
            unzipDirectory=str(self.folder),
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName=self.name,
        )

    def instantiate(self) -> Loaded:
        self.fmu.instantiate(callbacks=self._callbacks)
        return self

    def init(self, parameters: dict | None = None, start: float = 0.0) -> Loaded:
        self.fmu.setupExperiment(startTime=start)
        for name, value in (parameters or {}).items():
            self.set(name, value)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        return self

    def refs(self, names) -> list[int]:
        return [self.vr[n] for n in names]

    def set(self, name: str, value) -> None:
        kind = self.variables[name].type
        if kind == "String":
            self.fmu.setString([self.vr[name]], [value])
        elif kind == "Integer":
            self.fmu.setInteger([self.vr[name]], [int(value)])
        elif kind == "Boolean":
            self.fmu.setBoolean([self.vr[name]], [bool(value)])
        else:
            self.fmu.setReal([self.vr[name]], [float(value)])

    def get(self, names) -> np.ndarray:
        return np.array(self.fmu.getReal(self.refs(names)))

    def outputs(self) -> list[str]:
        return [
            v.name for v in self.md.modelVariables if v.causality == "output" and v.type == "Real"
        ]

    def status_of(self, function: str, *args) -> int:
        """Raw FMI status of one call (no exception), for the bad-call tests."""
        return getattr(self.fmu.dll, function)(self.fmu.component, *args)

    def close(self) -> None:
        self.fmu.terminate()
        self.fmu.freeInstance()
