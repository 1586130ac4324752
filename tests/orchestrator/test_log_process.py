"""The log writer process: a failure to write stops the run with the writer's own message; it runs
below the master's priority."""

from __future__ import annotations

import os
import resource
from types import SimpleNamespace

import numpy as np
import pytest

from orchestrator.log.writer_process import WRITER_NICE, LogError, LogProcess

FILE_LIMIT_BYTES = 2 << 20  # what the writer may write, as if the disk were full beyond it


def _components():
    rng = np.random.default_rng(2)
    names = {
        "trajectory": [f"{f}[{i}]" for f in ("Xd", "dXd", "ddXd") for i in range(1, 7)],
        "plant": [f"{f}[{i}]" for f in ("X", "dX") for i in range(1, 7)]
        + [f"T[{i}]" for i in range(1, 9)],
    }
    return {
        name: SimpleNamespace(
            name=name, outputs=outputs, out_values=rng.normal(size=len(outputs)), geometry=None
        )
        for name, outputs in names.items()
    }


def test_a_writer_that_cannot_write_stops_the_run_with_its_own_message(tmp_path):
    components = _components()
    log = LogProcess(tmp_path / "run.mcap", {"run": {"scenario": "x"}}, {}, components, 5e-4, 1)
    soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
    resource.setrlimit(resource.RLIMIT_FSIZE, (FILE_LIMIT_BYTES, hard))  # the writer inherits it
    try:
        log.__enter__()
    finally:
        resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))
    log.wait_ready()
    with pytest.raises(LogError, match="File too large") as raised:
        for k in range(200_000):  # about 18 MB of log, nine times what may be written
            for comp in components.values():
                comp.out_values += 1e-3
            log.record(k, k * 5e-4)
    assert "stopped" in str(raised.value) and str(tmp_path / "run.mcap") in str(raised.value)
    assert k < 150_000  # the run stopped soon after the writer did, not at its end
    log.__exit__(LogError, raised.value, None)


def test_every_thread_of_the_writer_runs_below_the_masters_priority(tmp_path):
    components = _components()
    with LogProcess(tmp_path / "run.mcap", {}, {}, components, 5e-4, 1) as log:
        log.wait_ready()
        log.record(0, 0.0, initial=True)
        log.flush()
        threads = os.listdir(f"/proc/{log._process.pid}/task")
        nice = [os.getpriority(os.PRIO_PROCESS, int(tid)) for tid in threads]
    expected = min(19, os.getpriority(os.PRIO_PROCESS, 0) + WRITER_NICE)
    assert nice and nice == [expected] * len(threads), nice
