"""The master's compiled connections: every input gets its source's value, however ports are laid out."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from component_api.component import Component
from orchestrator.cosim.master import Master


class Counter(Component):
    """A component whose outputs are its name's offset plus the step count, and which keeps its inputs."""

    def __init__(self, name: str, n_in: int, n_out: int, offset: float) -> None:
        self.name, self.offset = name, offset
        self.inputs = [f"u[{i}]" for i in range(1, n_in + 1)]
        self.outputs = [f"y[{i}]" for i in range(1, n_out + 1)]
        self.in_values, self.out_values = np.zeros(n_in), np.zeros(n_out)
        self.seen: list[np.ndarray] = []

    def initialize(self, t: float) -> None:
        self.out_values[:] = self.offset + np.arange(len(self.outputs))

    def advance(self, t: float, h: float) -> None:
        self.seen.append(self.in_values.copy())
        self.out_values += 100.0


# input i <- output j
SCRAMBLED = {i: int(j) for i, j in enumerate(np.random.default_rng(3).permutation(12))}
SWAPPED_HALVES = {i: (i + 6) % 12 for i in range(12)}  # two consecutive runs: copied as slices


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
@pytest.mark.parametrize(
    "mapping", [SCRAMBLED, SWAPPED_HALVES], ids=["scrambled", "swapped-halves"]
)
def test_scrambled_and_consecutive_ports_all_reach_their_inputs(algorithm, mapping):
    src, dst = Counter("src", 0, 12, 0.0), Counter("dst", 12, 0, 0.0)
    links = [("src", f"y[{j + 1}]", "dst", f"u[{i + 1}]") for i, j in mapping.items()]
    scenario = SimpleNamespace(
        order=["src", "dst"], stop_time_s=3e-3, step_s=1e-3, algorithm=algorithm
    )
    master = Master(scenario, {"src": src, "dst": dst}, links)
    master.initialize(0.0)
    master.run()
    expected_source = np.array([mapping[i] for i in range(12)], dtype=float)
    # Gauss-Seidel sees this step's outputs, Jacobi the last step's
    for k, seen in enumerate(dst.seen):
        step_outputs = expected_source + 100.0 * (k + 1 if algorithm == "gauss-seidel" else k)
        assert np.array_equal(seen, step_outputs), (algorithm, k)


@pytest.mark.parametrize("every", [1, 4, 10, 25])
def test_run_logs_after_each_step_and_calls_on_every_after_each_batch_and_the_last(every):
    src = Counter("src", 0, 1, 0.0)
    scenario = SimpleNamespace(
        order=["src"], stop_time_s=10e-3, step_s=1e-3, algorithm="gauss-seidel"
    )
    master = Master(scenario, {"src": src}, [])
    master.initialize(0.0)
    calls = []
    log = SimpleNamespace(
        log_every=1, record=lambda k, t: calls.append(("step", k, t, src.out_values[0]))
    )
    steps = master.run(log, lambda k, t: calls.append(("every", k, t)), every)
    assert steps == 10
    assert [c[1:] for c in calls if c[0] == "step"] == [
        (k, k * 1e-3, 100.0 * (k + 1)) for k in range(10)
    ]
    batch_ends = sorted({min(k + every, 10) - 1 for k in range(0, 10, every)})
    assert [c[1:] for c in calls if c[0] == "every"] == [(k, k * 1e-3) for k in batch_ends]
    # after the last step's record
    assert [c[1] for c in calls][-1] == 9 and calls[-1][0] == "every"
