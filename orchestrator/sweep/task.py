"""One sweep run, as a Dask task: the single-run path of `wdpr-cosim run` (orchestrator.run and
orchestrator.metrics, the same code), its log kept in memory unless asked for, flattened into
one row of the results table.

A worker process runs many tasks: the FMUs are extracted once into the content-keyed cache
(fmu_runtime.extract), their Python and the compiled kernels stay loaded in the worker, so a run
after the first pays no compile. A run that diverges or whose component fails is a row
(``outcome``, ``stopped_at_s``, ``error``), never an exception out of the task.
"""

from __future__ import annotations

import math
import os
import re
import socket
import time
from pathlib import Path
from typing import Any

from ..errors import CosimError
from ..log_reader import read_run
from ..metrics import compute_metrics
from ..run import run_scenario
from ..scenario import Scenario

SKIPPED = {"definitions", "components", "meaning", "normalised_by", "zeta_source", "section", "trajectory", "detail"}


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
        elif isinstance(value, list) and len(value) == 2 and all(isinstance(v, (int, float)) for v in value):
            out[prefix + ".min"], out[prefix + ".max"] = float(value[0]), float(value[1])
        elif value is None:
            out[prefix] = math.nan

    claims = metrics.get("claims", {})
    walk("", {k: v for k, v in metrics.items() if k not in ("claims", "outcome")})
    for verdict in claims.get("verdicts", []):
        name = "claims." + slug(verdict["claim"])
        out[name + ".measured"] = math.nan if verdict["measured"] is None else float(verdict["measured"])
        out[name + ".met"] = bool(verdict["met"])
        out[name + ".holds_from_s"] = math.nan if verdict["holds_from_s"] is None else float(verdict["holds_from_s"])
        if verdict.get("bound_value") is not None:
            out[name + ".bound"] = float(verdict["bound_value"])
    if claims.get("verdicts"):
        out["claims_met"], out["claims_of"] = float(claims["met"]), float(claims["of"])
    return out


def worker_name() -> str:
    try:
        from distributed import get_worker

        return get_worker().address
    except (ImportError, ValueError):
        return f"{socket.gethostname()}:{os.getpid()}"


def run_task(run_id: str, overrides: dict[str, Any], scenario: Scenario, variant: str | None,
             log_path: str | None = None) -> dict[str, Any]:
    """Run one scenario and return its row (see the module docstring)."""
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
        row.update(outcome=status, stopped_at_s=math.nan if status == "completed" else metrics.get("duration_s", 0.0),
                   error=error or metrics.get("outcome", {}).get("detail", ""))
        row.update(flatten(metrics))
    row.update(wall_s=time.perf_counter() - start, startup_s=startup, worker=worker_name())
    return row
