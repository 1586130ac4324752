"""Random FMI call sequences against both FMUs, each bad call checked against a twin.

Two instances of one FMU (in one process, as an importer holds them) get the same good calls;
every bad call goes to the first only, must return fmi2Error with a message that names the
cause (never "internal error"), must not take long, and must leave that instance exactly as
its twin: the same outputs and the same serialized FMU state, bit for bit. Bad calls include
garbage and corrupted FMU states (flipped bytes, cut short, another FMU's, and well-formed
ones that do not load). Reproducible: the seed is WDPR_FUZZ_SEED (default 2026); a failure
names the seed, the FMU and the case.
"""

from __future__ import annotations

import ctypes
import hashlib
import json
import os
import time

import numpy as np
import pytest

from tests.conformance.conftest import CASES
from tests.conformance.harness import Loaded

FMI2_ERROR = 3
SEED = int(os.environ.get("WDPR_FUZZ_SEED", "2026"))
CASES_PER_FMU = 600  # four FMUs: 2,400 cases, each a bad call after 0-3 good ones
FRESH_EVERY = 150  # a new pair of instances (and a new random initialisation) this often
SLOWEST_CALL_S = 5.0  # a bad call that takes longer than this is a hang

one = ctypes.c_uint * 1
real = ctypes.c_double * 1


class Pair:
    """The fuzzed instance and its twin, initialised alike."""

    def __init__(self, path, case, rng: np.random.Generator) -> None:
        self.case, self.rng = case, rng
        self.a, self.b = Loaded(path, "fuzzed").instantiate(), Loaded(path, "twin").instantiate()
        self.t, self.memo = 0.0, {}
        for inst in (self.a, self.b):
            inst.init()
        self.outputs = self.a.refs(self.a.outputs())
        self.saved: bytes | None = None

    def close(self) -> None:
        self.a.close()
        self.b.close()

    # ---- good calls: both instances ---------------------------------------------------------
    def good(self) -> str:
        kind = self.rng.choice(["step", "step", "step", "inputs", "save", "restore"])
        if kind in ("step", "inputs"):
            values = self.case.inputs(self.a, self.t, self.memo)
            for inst in (self.a, self.b):
                inst.fmu.setReal(inst.refs(values), list(values.values()))
        if kind == "step":
            h = float(self.rng.choice([2.5e-4, 5e-4, 1e-3]))
            for inst in (self.a, self.b):
                inst.fmu.doStep(self.t, h)
            self.t += h
        elif kind == "save":
            self.saved = state_bytes(self.a)
            assert self.saved == state_bytes(self.b)
        elif kind == "restore" and self.saved is not None:
            for inst in (self.a, self.b):
                set_state(inst, self.saved)
            self.t = json.loads(header_of(self.saved))["time_s"]
        return kind

    # ---- bad calls: the fuzzed instance only ------------------------------------------------
    def bad(self) -> tuple[str, int]:
        a, rng = self.a, self.rng
        kind = str(
            rng.choice(
                [
                    "step size",
                    "step time",
                    "input not finite",
                    "unknown reference",
                    "output set",
                    "fixed parameter",
                    "string not utf-8",
                    "string of a fixed parameter",
                    "read unknown reference",
                    "debug category",
                    "out of sequence",
                    "state flipped",
                    "state cut",
                    "state garbage",
                    "state of another fmu",
                    "state that does not load",
                    "state with a wrong array",
                ]
            )
        )
        # a source (the trajectory) has no input; the disturbance has no String
        an_input = next((n for n, v in a.variables.items() if v.causality == "input"), None)
        a_string = next((n for n, v in a.variables.items() if v.type == "String"), None)
        if kind == "input not finite" and an_input is None:
            kind = "fixed parameter"
        if kind == "state that does not load" and a_string is None:
            kind = "state with a wrong array"
        if kind == "step size":
            h = float(rng.choice([0.0, -1e-3, np.nan, np.inf, 1e5, 1.000001, -np.inf]))
            return kind, a.status_of("fmi2DoStep", ctypes.c_double(self.t), ctypes.c_double(h), 1)
        if kind == "step time":
            t = float(rng.choice([self.t + 1.0, self.t - 1e-3, np.nan, -1e9]))
            return kind, a.status_of("fmi2DoStep", ctypes.c_double(t), ctypes.c_double(1e-3), 1)
        if kind == "input not finite":
            value = float(rng.choice([np.nan, np.inf, -np.inf]))
            return kind, a.status_of("fmi2SetReal", one(a.vr[an_input]), 1, real(value))
        if kind == "unknown reference":
            return kind, a.status_of("fmi2SetReal", one(int(rng.integers(5000, 2**31))), 1, real(1))
        if kind == "output set":
            return kind, a.status_of("fmi2SetReal", one(self.outputs[0]), 1, real(1.0))
        if kind == "fixed parameter":
            name = next(n for n, v in a.variables.items() if v.causality == "parameter")
            if a.variables[name].type == "String":
                name = next(
                    n
                    for n, v in a.variables.items()
                    if v.causality == "parameter" and v.type == "Real"
                )
            return kind, a.status_of("fmi2SetReal", one(a.vr[name]), 1, real(1.0))
        if kind in ("string not utf-8", "string of a fixed parameter"):
            text = bytes(rng.integers(128, 256, 8).tolist()) if kind == "string not utf-8" else b"x"
            # without a String, a Real: refused as not a String
            target = a.vr[a_string] if a_string is not None else self.outputs[0]
            return kind, a.status_of("fmi2SetString", one(target), 1, (ctypes.c_char_p * 1)(text))
        if kind == "read unknown reference":
            return kind, a.status_of("fmi2GetReal", one(10**6), 1, real())
        if kind == "debug category":
            names = (ctypes.c_char_p * 1)(b"logEverything")
            return kind, a.status_of("fmi2SetDebugLogging", 1, 1, names)
        if kind == "out of sequence":
            call = str(rng.choice(["fmi2EnterInitializationMode", "fmi2ExitInitializationMode"]))
            return kind, a.status_of(call)
        good = state_bytes(a)
        if kind == "state flipped":
            data = bytearray(good)
            for i in rng.integers(0, len(data), int(rng.integers(1, 9))):
                data[i] ^= int(rng.integers(1, 256))
            blob = bytes(data)
        elif kind == "state cut":
            blob = good[: int(rng.integers(0, len(good)))]
        elif kind == "state garbage":
            blob = bytes(rng.integers(0, 256, int(rng.integers(0, 4096))).tolist())
        elif kind == "state of another fmu":
            blob = other_fmu_state(self.case.name)
        elif kind == "state that does not load":
            blob = rewrite(good, lambda h, arrays: h["strings"].__setitem__(0, "nonexistent"))
        else:  # well-formed, digest right, one array a value short
            blob = rewrite(good, shorten_integers)
        return kind, set_state_status(a, blob)


def header_of(blob: bytes) -> bytes:
    n = int.from_bytes(blob[:8], "little")
    return blob[8 : 8 + n]


def rewrite(blob: bytes, change) -> bytes:
    """A state with its header changed by ``change(header, array_bytes)`` and its digest made
    right again (the layout is fmu_runtime.slave_base's, documented there)."""
    body = blob[:-32]
    n = int.from_bytes(body[:8], "little")
    header = json.loads(body[8 : 8 + n])
    arrays = bytearray(body[8 + n :])
    arrays = change(header, arrays) or arrays
    text = json.dumps(header).encode()
    new = len(text).to_bytes(8, "little") + text + bytes(arrays)
    return new + hashlib.sha256(new).digest()


def shorten_integers(header: dict, arrays: bytearray) -> bytearray:
    offset = 0
    for entry in header["arrays"]:
        name, dtype, shape = entry
        size = int(np.prod(shape)) * np.dtype(dtype).itemsize
        if name == "values.Integer" and shape[0] > 0:
            entry[2] = [shape[0] - 1]
            return arrays[: offset + size - 8] + arrays[offset + size :]
        offset += size
    header["phase"] = "no such phase"  # (no Integer values: a phase that does not exist)
    return arrays


def state_bytes(inst: Loaded) -> bytes:
    state = inst.fmu.getFMUstate()
    blob = bytes(inst.fmu.serializeFMUstate(state))
    inst.fmu.freeFMUstate(state)
    return blob


def set_state(inst: Loaded, blob: bytes) -> None:
    state = inst.fmu.deSerializeFMUstate(blob)
    inst.fmu.setFMUstate(state)
    inst.fmu.freeFMUstate(state)


def set_state_status(inst: Loaded, blob: bytes) -> int:
    state = inst.fmu.deSerializeFMUstate(blob)
    try:
        return inst.status_of("fmi2SetFMUstate", state)
    finally:
        inst.fmu.freeFMUstate(state)


_OTHER: dict[str, bytes] = {}


def other_fmu_state(name: str) -> bytes:
    return _OTHER[next(n for n in CASES if n != name)]


@pytest.fixture(scope="module")
def other_states(fmu_paths):
    for name, path in fmu_paths.items():
        inst = Loaded(path, "other").instantiate().init()
        _OTHER[name] = state_bytes(inst)
        inst.close()


def test_random_call_sequences_leave_a_refused_instance_exactly_as_its_twin(case, other_states):
    c, path = case
    rng = np.random.default_rng([SEED, sorted(CASES).index(c.name)])
    pair, kinds, slowest = None, {}, 0.0
    for k in range(CASES_PER_FMU):
        where = f"seed {SEED}, {c.name}, case {k}"
        if k % FRESH_EVERY == 0:
            if pair is not None:
                pair.close()
            pair = Pair(path, c, rng)
        for _ in range(int(rng.integers(0, 4))):
            pair.good()
        before = len(pair.a.messages)
        start = time.perf_counter()
        kind, status = pair.bad()
        took = time.perf_counter() - start
        slowest = max(slowest, took)
        kinds[kind] = kinds.get(kind, 0) + 1
        said = [m for _, _, m in pair.a.messages[before:]]
        assert status == FMI2_ERROR, f"{where}: {kind} returned {status} ({said})"
        assert said and all("internal error" not in m for m in said), f"{where}: {kind}: {said}"
        assert took < SLOWEST_CALL_S, f"{where}: {kind} took {took:.1f} s"
        assert pair.a.fmu.getReal(pair.outputs) == pair.b.fmu.getReal(pair.outputs), where
        assert state_bytes(pair.a) == state_bytes(pair.b), f"{where}: {kind} changed the state"
    pair.close()
    assert len(kinds) >= 15, kinds  # nearly every kind of bad call was made
    print(f"{c.name}: {CASES_PER_FMU} cases, slowest bad call {slowest * 1e3:.1f} ms, {kinds}")
