"""One sweep run, as a Dask task: the single-run path of `wdpr-cosim run` (orchestrator.cosim.run and
orchestrator.report.metrics, the same code), its log kept in memory unless asked for, flattened into
one row of the results table.

A worker process runs many tasks: the FMUs are extracted once into the content-keyed cache
(fmu_runtime.extract), their Python and the compiled kernels stay loaded in the worker, so a run
after the first pays no compile.

Dask's nanny starts its workers with MALLOC_TRIM_THRESHOLD_=65536 (distributed's
``nanny.pre-spawn-environ``), which turns off glibc's dynamic mmap threshold: every allocation
above 128 KiB is then an mmap and a page-faulting munmap, and a run here took 1.8-2.2 times as
long as in a plain process (0.23-0.29 s against 0.12-0.14 s for a 2 s run; measured). The first
task in a process therefore sets the thresholds back to what a plain process ends up with after
its first large allocations (``_restore_malloc``: trim at 128 MiB, mmap from 32 MiB): memory is
returned to the system less eagerly, which is harmless for a worker that runs one
simulation at a time. A run that diverges or whose component fails is a row
(``outcome``, ``stopped_at_s``, ``error``), never an exception out of the task.
"""

from __future__ import annotations

import ctypes
import math
import os
import re
import socket
import sys
import time
from pathlib import Path
from typing import Any

from component_api.errors import CosimError
from orchestrator.cosim.run import run_scenario
from orchestrator.cosim.scenario import Scenario
from orchestrator.log.reader import read_run
from orchestrator.report.metrics import compute_metrics

SKIPPED = {
    "definitions",
    "components",
    "meaning",
    "normalised_by",
    "zeta_source",
    "section",
    "trajectory",
    "detail",
}


def slug(text: str) -> str:
    return re.sub(r"[^a-z0-9]+", "_", text.lower()).strip("_")


def flatten(metrics: dict) -> dict[str, Any]:
    """The numbers and verdicts of metrics.json as flat columns: ``axes.x.rms_error``,
    ``axes.x.relative_error_range.min``, ``claims.<claim>.measured`` / ``.met`` / ``.holds_from_s``."""
    out: dict[str, Any] = {}

    def walk(prefix: str, value: Any) -> None:
        if isinstance(value, dict):
            for k, v in value.items():
                if k not in SKIPPED:
                    walk(f"{prefix}.{k}" if prefix else k, v)
        elif isinstance(value, bool):
            out[prefix] = value
        elif isinstance(value, (int, float)):
            out[prefix] = float(value)
        elif (
            isinstance(value, list)
            and len(value) == 2
            and all(isinstance(v, (int, float)) for v in value)
        ):
            out[prefix + ".min"], out[prefix + ".max"] = float(value[0]), float(value[1])
        elif value is None:
            out[prefix] = math.nan

    claims = metrics.get("claims", {})
    walk("", {k: v for k, v in metrics.items() if k not in ("claims", "outcome")})
    for verdict in claims.get("verdicts", []):
        name = "claims." + slug(verdict["claim"])
        out[name + ".measured"] = (
            math.nan if verdict["measured"] is None else float(verdict["measured"])
        )
        out[name + ".met"] = bool(verdict["met"])
        out[name + ".holds_from_s"] = (
            math.nan if verdict["holds_from_s"] is None else float(verdict["holds_from_s"])
        )
        if verdict.get("bound_value") is not None:
            out[name + ".bound"] = float(verdict["bound_value"])
    if claims.get("verdicts"):
        out["claims_met"], out["claims_of"] = float(claims["met"]), float(claims["of"])
    return out


_MALLOC_RESTORED = False
M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3  # glibc's mallopt parameters


def _restore_malloc() -> None:
    """Undo the nanny's MALLOC_TRIM_THRESHOLD_ (see the module docstring), once per process."""
    global _MALLOC_RESTORED
    if (
        _MALLOC_RESTORED
        or "MALLOC_TRIM_THRESHOLD_" not in os.environ
        or not sys.platform.startswith("linux")
    ):
        return
    _MALLOC_RESTORED = True
    try:
        libc = ctypes.CDLL("libc.so.6")
        libc.mallopt(M_TRIM_THRESHOLD, 128 * 2**20)
        libc.mallopt(M_MMAP_THRESHOLD, 32 * 2**20)
    except (OSError, AttributeError):  # not glibc: nothing to undo
        pass


def worker_name() -> str:
    try:
        from distributed import get_worker

        return get_worker().address
    except (ImportError, ValueError):
        return f"{socket.gethostname()}:{os.getpid()}"


def run_task(
    run_id: str,
    overrides: dict[str, Any],
    scenario: Scenario,
    variant: str | None,
    log_path: str | None = None,
) -> dict[str, Any]:
    """Run one scenario and return its row (see the module docstring)."""
    _restore_malloc()
    start = time.perf_counter()
    error = ""
    if log_path is None:
        result = run_scenario(scenario, None, variant)
        data, startup = result.run_data, result.startup_s
        if result.error is not None:
            error = str(result.error).splitlines()[0]
    else:
        path = Path(log_path)
        path.parent.mkdir(parents=True, exist_ok=True)
        startup = math.nan
        try:
            startup = run_scenario(scenario, path, variant).startup_s
        except CosimError as exc:
            error = str(exc).splitlines()[0]
        data = read_run(path) if path.exists() else None
    row: dict[str, Any] = {"run_id": run_id, **overrides}
    if data is None:  # nothing ran (a component failed to start): no log to judge
        row.update(outcome="failed", stopped_at_s=0.0, error=error or "no log")
    else:
        metrics = compute_metrics(data)
        status = metrics.get("outcome", {}).get("status", "unknown")
        row.update(
            outcome=status,
            stopped_at_s=math.nan if status == "completed" else metrics.get("duration_s", 0.0),
            error=error or metrics.get("outcome", {}).get("detail", ""),
        )
        row.update(flatten(metrics))
    row.update(wall_s=time.perf_counter() - start, startup_s=startup, worker=worker_name())
    return row
