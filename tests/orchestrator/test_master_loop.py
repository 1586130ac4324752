"""The master's compiled loop steps a co-simulation as its Python loop does: the same log bit for
bit (both algorithms, a log_every above 1, across the log writer's blocks), the same failure at
the same step, and the Python loop wherever a component has no compiled step."""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest
from numba import cfunc

from component_api.component import Component, NativeStep
from component_api.errors import CosimError
from fmu_runtime.native import DONE, STEP_SIGNATURE, ArgumentTable, compiled_address
from orchestrator.cosim import fmu_step, master_loop
from orchestrator.cosim.blocks import DisturbanceBlock, TrajectoryBlock
from orchestrator.cosim.master import Master
from orchestrator.cosim.run import run_scenario
from orchestrator.cosim.scenario import load_scenario
from orchestrator.log.memory import MemoryLog
from orchestrator.log.reader import read_run
from tests.orchestrator.conftest import short_scenario
from tests.orchestrator.test_master import Counter


@pytest.fixture(autouse=True)
def _library():
    assert fmu_step.load_loop() is not None, "no C compiler: the compiled loop is not tested"


def _run(scenario, monkeypatch, loop: str, out=None):
    monkeypatch.setenv(master_loop.DISABLE, "1" if loop == "python" else "0")
    result = run_scenario(scenario, out)
    data = result.run_data if out is None else read_run(result.mcap_path)
    assert data.metadata["master"] == {"loop": loop}
    return result, data


def _assert_same_topics(a, b):
    assert set(a.topics) == set(b.topics)
    for topic, fields in a.topics.items():
        assert set(fields) == set(b.topics[topic]), topic
        for name, values in fields.items():
            np.testing.assert_array_equal(b.topics[topic][name], values, err_msg=f"{topic} {name}")


@pytest.mark.parametrize("algorithm, log_every", [("gauss-seidel", 1), ("jacobi", 3)])
def test_the_compiled_loop_gives_the_python_loops_run_bit_for_bit(
    built_fmus, tmp_path, monkeypatch, algorithm, log_every
):
    scenario = dataclasses.replace(
        load_scenario(short_scenario(tmp_path, "paper-6dof-honest", built_fmus, stop_time_s=0.1)),
        algorithm=algorithm,
        log_every=log_every,
    )
    _, python = _run(scenario, monkeypatch, "python")
    _, compiled = _run(scenario, monkeypatch, "compiled")
    assert len(compiled.topics["/plant/state"]["t"]) == len(range(0, 200, log_every)) + 1
    _assert_same_topics(python, compiled)


def test_the_compiled_loop_fills_the_log_writers_blocks_as_the_python_loop_does(
    built_fmus, tmp_path, monkeypatch
):
    # 0.2 s: 400 steps, three full blocks of 128 rows and a part
    scenario = load_scenario(short_scenario(tmp_path, "paper-6dof", built_fmus, stop_time_s=0.2))
    _, python = _run(scenario, monkeypatch, "python", tmp_path / "python.mcap")
    _, compiled = _run(scenario, monkeypatch, "compiled", tmp_path / "compiled.mcap")
    assert compiled.complete and len(compiled.topics["/plant/state"]["t"]) == 401
    _assert_same_topics(python, compiled)


def test_a_failing_fmu_stops_the_compiled_loop_where_the_python_loop_stops(
    built_fmus, tmp_path, monkeypatch
):
    scenario = load_scenario(
        short_scenario(tmp_path, "paper-6dof-literal", built_fmus, stop_time_s=0.2)
    )
    python, python_data = _run(scenario, monkeypatch, "python")
    compiled, compiled_data = _run(scenario, monkeypatch, "compiled")
    assert "fmi2DoStep failed at t = 0.073500 s" in str(compiled.error)
    assert str(compiled.error) == str(python.error)
    _assert_same_topics(python_data, compiled_data)


def _blocks() -> tuple[SimpleNamespace, dict[str, Component], list[tuple[str, str, str, str]]]:
    trajectory = TrajectoryBlock("reference", {})
    disturbance = DisturbanceBlock("wrench", {"scale": 0.5})
    # the disturbance sees the reference as both Xd and X, shifted by one axis (a gather)
    links = [("reference", f"Xd[{i}]", "wrench", f"Xd[{i}]") for i in range(1, 7)]
    links += [("reference", f"Xd[{i % 6 + 1}]", "wrench", f"X[{i}]") for i in range(1, 7)]
    links += [("reference", f"dXd[{i}]", "wrench", f"dX[{i}]") for i in range(1, 7)]
    scenario = SimpleNamespace(
        order=["reference", "wrench"], stop_time_s=0.05, step_s=1e-3, algorithm="gauss-seidel"
    )
    return scenario, {"reference": trajectory, "wrench": disturbance}, links


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_signal_blocks_step_compiled_to_the_values_of_their_python_advance(monkeypatch, algorithm):
    rows = {}
    for loop in ("python", "compiled"):
        monkeypatch.setenv(master_loop.DISABLE, "1" if loop == "python" else "0")
        scenario, components, links = _blocks()
        scenario.algorithm = algorithm
        master = Master(scenario, components, links)
        master.initialize(0.0)
        log = MemoryLog({}, {}, components, scenario.step_s, 1, 50)
        assert master.run(log) == 50 and master.loop_kind == loop
        buffer, used = log.row_buffer()
        rows[loop] = buffer[:used].copy()
    # [k, t, 0] then the 18 trajectory and 6 disturbance outputs, of every step
    assert rows["python"].shape == (50, 27) and np.all(np.any(rows["python"][:, 3:] != 0, axis=0))
    np.testing.assert_array_equal(rows["compiled"], rows["python"])


def test_one_component_without_a_compiled_step_keeps_the_whole_run_in_python(monkeypatch):
    monkeypatch.delenv(master_loop.DISABLE, raising=False)
    scenario, components, links = _blocks()
    components["counter"] = Counter("counter", 0, 1, 0.0)
    scenario.order.append("counter")
    master = Master(scenario, components, links)
    master.initialize(0.0)
    master.run()
    assert master.loop_kind == "python" and components["counter"].out_values[0] == 5000.0


@cfunc(STEP_SIGNATURE)
def _done_before_5_ms(table, t, h):
    return DONE if t < 4.5e-3 else 0


class Failing(Component):
    """A kernel block whose compiled step fails from its sixth step (t = 5 ms) on."""

    name, inputs, outputs = "failing", [], ["y"]

    def __init__(self) -> None:
        self.in_values, self.out_values = np.zeros(0), np.zeros(1)
        self.table = ArgumentTable()
        self.table.add(self.out_values)

    def initialize(self, start_time_s: float) -> None:
        pass

    def advance(self, t: float, h: float) -> None:
        raise AssertionError("the compiled loop calls the compiled step")

    def native_step(self) -> NativeStep:
        return NativeStep(
            NativeStep.KERNEL,
            compiled_address(_done_before_5_ms),
            self.table.address,
            self.table,
            self._failed,
        )

    def _failed(self, t: float, status: int, detail: int):
        raise CosimError(self.name, "its compiled step", t, f"the kernel returned {status}")


def test_a_failing_kernel_step_raises_at_its_step_after_the_rows_before_it_are_logged(
    monkeypatch,
):
    monkeypatch.delenv(master_loop.DISABLE, raising=False)
    comp = Failing()
    scenario = SimpleNamespace(
        order=["failing"], stop_time_s=0.05, step_s=1e-3, algorithm="gauss-seidel"
    )
    master = Master(scenario, {"failing": comp}, [])
    master.initialize(0.0)
    log = MemoryLog({}, {}, {"failing": comp}, scenario.step_s, 1, 50)
    with pytest.raises(CosimError, match=r"failing: its compiled step failed at t = 0.005000 s"):
        master.run(log, every=16)
    rows, used = log.row_buffer()
    assert used == 5 and rows[:5, 0].tolist() == [0.0, 1.0, 2.0, 3.0, 4.0]


@pytest.mark.parametrize("loop", ["compiled", "python"])
def test_work_beside_the_loop_starts_once_and_only_beside_a_compiled_one(
    built_fmus, tmp_path, monkeypatch, loop
):
    scenario = load_scenario(short_scenario(tmp_path, "paper-6dof", built_fmus, stop_time_s=0.1))
    monkeypatch.setenv(master_loop.DISABLE, "1" if loop == "python" else "0")
    calls = []
    run_scenario(scenario, tmp_path / "run.mcap", beside_compiled_loop=lambda: calls.append(1))
    assert calls == ([1] if loop == "compiled" else [])
