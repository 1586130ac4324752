"""The adapter in a real co-simulation: controller FMU -> PMAC protocol over TCP -> servo core."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from mcap.reader import make_reader

from orchestrator.log_reader import read_run
from orchestrator.run import run_scenario
from orchestrator.scenario import load_scenario

from tests.orchestrator.conftest import short_scenario


def _run(built_fmus, tmp_path: Path, name: str):
    scenario = load_scenario(short_scenario(tmp_path, "prototype-1dof-pmac", built_fmus, stop_time_s=0.1))
    return read_run(run_scenario(scenario, tmp_path / f"{name}.mcap").mcap_path)


def test_lockstep_adapter_run_is_reproduced_bit_for_bit_and_tracks(built_fmus, tmp_path):
    a, b = _run(built_fmus, tmp_path, "a"), _run(built_fmus, tmp_path, "b")
    for topic in ("/plant/state", "/plant/motors", "/controller/output"):
        for field, values in a.topics[topic].items():
            assert np.array_equal(values, b.topics[topic][field]), (topic, field)
    X, Xd = a.topics["/plant/state"]["X"][:-1], a.topics["/reference"]["Xd"]
    assert len(X) == 113  # 0.1 s at 2 servo cycles per tick
    assert np.max(np.abs(X - Xd)[:, 0]) < 2e-3  # follows the 1-DOF path within 2 mm from the start
    assert np.max(np.abs(a.topics["/controller/output"]["tau"])) <= 0.64 + 1e-12
    with open(tmp_path / "a.mcap", "rb") as f:  # the 3D view works for hardware runs too (geometry from the adapter)
        wires = list(make_reader(f).iter_messages(topics=["/foxglove/wires"]))
    assert len(wires) >= 5
