"""Build every FMU once per test session, and describe how to drive each one."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from fmu_runtime.build_all import build_all
from tests.conformance.harness import Loaded


@dataclass(frozen=True)
class Case:
    """How the generic conformance tests exercise one FMU."""

    name: str
    # (instance, time, memo) -> input values
    inputs: Callable[[Loaded, float, dict], dict[str, float]]
    bad_parameters: dict[str, object]  # parameter -> a value the FMU must refuse
    step_s: float = 1e-3
    state_outputs: tuple[str, ...] | None = None  # outputs that integrate over time (None: all)


def plant_inputs(inst: Loaded, t: float, memo: dict) -> dict[str, float]:
    if "hold" not in memo:
        memo["hold"] = inst.get([f"tau_hold[{i}]" for i in range(1, 9)])
    tau = memo["hold"] * (1.0 + 0.2 * np.sin(2 * np.pi * 2.0 * t + np.arange(8)))
    return {f"tau[{i + 1}]": float(v) for i, v in enumerate(tau)}


def controller_inputs(inst: Loaded, t: float, memo: dict) -> dict[str, float]:
    from wdpr.trajectories import paper_6dof

    Xd, dXd, ddXd = paper_6dof().evaluate(t)
    offset = 1e-3 * np.sin(3.0 * t + np.arange(6))  # a measured pose near the desired one
    values = {}
    for name, vec in (
        ("Xd", Xd),
        ("dXd", dXd),
        ("ddXd", ddXd),
        ("X", Xd + offset),
        ("dX", dXd + 3e-3 * np.cos(3.0 * t + np.arange(6))),
    ):
        values.update({f"{name}[{i + 1}]": float(v) for i, v in enumerate(vec)})
    values.update({f"dtheta[{i + 1}]": float(0.5 * np.sin(2.0 * t + i)) for i in range(8)})
    return values


def no_inputs(inst: Loaded, t: float, memo: dict) -> dict[str, float]:
    return {}


def disturbance_inputs(inst: Loaded, t: float, memo: dict) -> dict[str, float]:
    from wdpr.trajectories import paper_6dof

    Xd, dXd, _ = paper_6dof().evaluate(t)
    values = {}
    for name, vec in (
        ("Xd", Xd),
        ("dXd", dXd),
        ("X", Xd + 1e-3 * np.sin(3.0 * t + np.arange(6))),
        ("dX", dXd + 3e-3 * np.cos(3.0 * t + np.arange(6))),
    ):
        values.update({f"{name}[{i + 1}]": float(v) for i, v in enumerate(vec)})
    return values


CASES = {
    "WDPRPlant": Case(
        "WDPRPlant",
        plant_inputs,
        {
            "mass_kg": -1.0,
            "wire_EA_N": 0.0,
            "screw_lead_m": float("nan"),
            "geometry": "no-such-frame",
            "wire_model": "springy",
        },
    ),
    "RBFAdaptivePD": Case(
        "RBFAdaptivePD",
        controller_inputs,
        {
            "gamma": -1.0,
            "nominal_mass_kg": 0.0,
            "Kd[3]": float("inf"),
            "mode": "fuzzy",
            "tension_handling": "magic",
            "geometry": "no-such-frame",
        },
        step_s=5e-4,
        state_outputs=("weight_norm",),
    ),
    "WDPRTrajectory": Case(
        "WDPRTrajectory",
        no_inputs,
        {"trajectory": "spiral", "translation_amplitude_m": -1.0, "attitude_amplitude_rad": 4.0},
        step_s=5e-4,
        state_outputs=(),
    ),
    "WDPRDisturbance": Case(
        "WDPRDisturbance",
        disturbance_inputs,
        {"mass_kg": -1.0, "d1": float("nan"), "axis_scales[4]": float("inf")},
        step_s=5e-4,
        state_outputs=(),
    ),
}


@pytest.fixture(scope="session")
def fmu_paths(tmp_path_factory) -> dict[str, Path]:
    built = build_all(tmp_path_factory.mktemp("dist"))
    return {p.stem: p for p in built}


@pytest.fixture(params=sorted(CASES))
def case(request, fmu_paths) -> tuple[Case, Path]:
    return CASES[request.param], fmu_paths[request.param]


def run(
    inst: Loaded, case: Case, steps: int, t0: float = 0.0, step_sizes=None, memo=None
) -> np.ndarray:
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
