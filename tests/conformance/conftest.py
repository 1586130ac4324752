"""Build every FMU once per test session, and describe how to drive each one."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import pytest

from fmu_runtime.build_all import build_all

from .harness import Loaded


@dataclass(frozen=True)
class Case:
    """How the generic conformance tests exercise one FMU."""

    name: str
    inputs: Callable[[Loaded, float, dict], dict[str, float]]  # (instance, time, memo) -> input values
    bad_parameters: dict[str, object]  # parameter -> a value the FMU must refuse
    step_s: float = 1e-3


def plant_inputs(inst: Loaded, t: float, memo: dict) -> dict[str, float]:
    if "hold" not in memo:
        memo["hold"] = inst.get([f"tau_hold[{i}]" for i in range(1, 9)])
    tau = memo["hold"] * (1.0 + 0.2 * np.sin(2 * np.pi * 2.0 * t + np.arange(8)))
    return {f"tau[{i + 1}]": float(v) for i, v in enumerate(tau)}


CASES = {
    "WDPRPlant": Case("WDPRPlant", plant_inputs,
                      {"mass_kg": -1.0, "wire_EA_N": 0.0, "screw_lead_m": float("nan"), "geometry": "no-such-frame",
                       "wire_model": "springy"}),
}


@pytest.fixture(scope="session")
def fmu_paths(tmp_path_factory) -> dict[str, Path]:
    built = build_all(tmp_path_factory.mktemp("dist"))
    return {p.stem: p for p in built}


@pytest.fixture(params=sorted(CASES))
def case(request, fmu_paths) -> tuple[Case, Path]:
    return CASES[request.param], fmu_paths[request.param]


def run(inst: Loaded, case: Case, steps: int, t0: float = 0.0, step_sizes=None, memo=None) -> np.ndarray:
    """Drive ``inst`` for ``steps`` steps; rows of all Real outputs after each step."""
    memo = {} if memo is None else memo
    outs = inst.outputs()
    out_refs = inst.refs(outs)
    rows, t = [], t0
    for k in range(steps):
        h = case.step_s if step_sizes is None else step_sizes[k]
        values = case.inputs(inst, t, memo)
        inst.fmu.setReal(inst.refs(values), list(values.values()))
        inst.fmu.doStep(t, h)
        t += h
        rows.append(inst.fmu.getReal(out_refs))
    return np.array(rows)
