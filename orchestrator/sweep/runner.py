"""Runs a sweep on Dask (dask.distributed): a LocalCluster of worker processes by default, or an
existing scheduler by address, to which it only submits.

Each run is one task (orchestrator.sweep.task.run_task). Results stream back in the order they
finish and go into the results table at once (orchestrator.sweep.table). A worker that dies
mid-run has its task rescheduled by the scheduler on another worker (up to its
``allowed-failures``); the table takes each run id once. Ctrl-C cancels what is still pending,
keeps every finished row, and ``--resume`` later runs only the missing ones.
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from orchestrator.sweep.runs import check_runs
from orchestrator.sweep.spec import Sweep, SweepError
from orchestrator.sweep.table import ResultsTable
from orchestrator.sweep.task import run_task

if TYPE_CHECKING:
    from distributed import Client, LocalCluster

RESULTS = "results.parquet"


@dataclass
class SweepResult:
    table: ResultsTable
    ran: int  # runs done by this call
    skipped: int  # runs already in the table (--resume)
    failed: int  # of those done now: not completed
    wall_s: float


class Progress:
    """done / failed / running / ETA on one line of stderr, redrawn in place (quiet when not a TTY)."""

    def __init__(self, total: int, enabled: bool) -> None:
        self.total, self.enabled, self.start = (
            total,
            enabled and sys.stderr.isatty(),
            time.perf_counter(),
        )
        self.done = self.failed = 0

    def update(self, running: int) -> None:
        if not self.enabled:
            return
        elapsed = time.perf_counter() - self.start
        eta = elapsed / self.done * (self.total - self.done) if self.done else float("nan")
        filled = int(30 * self.done / max(self.total, 1))
        sys.stderr.write(
            f"\r  [{'#' * filled}{'.' * (30 - filled)}] {self.done}/{self.total} done, {self.failed} failed, "
            f"{running} running, ETA {eta:5.0f} s "
        )
        sys.stderr.flush()

    def close(self) -> None:
        if self.enabled:
            sys.stderr.write("\n")


def _client(scheduler: str | None, workers: int | None) -> tuple[Client, LocalCluster | None]:
    from distributed import Client, LocalCluster

    if scheduler:
        try:
            return Client(scheduler, timeout="10s"), None
        except (OSError, TimeoutError) as exc:
            raise SweepError(
                [f"--scheduler {scheduler}: no Dask scheduler answers there ({exc})"]
            ) from exc
    import dask

    n = workers or os.cpu_count() or 1
    # the workers' statistical profiler samples the running task's stack every 10 ms (about 10 %
    # of a run's time here, measured); a sweep has no dashboard to show it on
    with dask.config.set({"distributed.worker.profile.enabled": False}):
        cluster = LocalCluster(
            n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None
        )
    return Client(cluster), cluster


def run_sweep(
    sweep: Sweep,
    out_dir: Path,
    scheduler: str | None = None,
    workers: int | None = None,
    max_runs: int | None = None,
    resume: bool = False,
    keep_logs: bool = False,
    progress: bool = True,
    on_row: Callable[[dict], None] | None = None,
) -> SweepResult:
    start = time.perf_counter()
    checked = check_runs(sweep, max_runs)  # every run, before any starts
    table = ResultsTable(out_dir / RESULTS)
    if table.path.exists() and not resume:
        raise SweepError(
            [f"{table.path} already exists: --resume runs what it lacks, or choose another --out"]
        )
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "sweep.toml").write_text(sweep.text)
    table.load()
    done = table.run_ids()
    todo = [
        (run, scenario, variant) for run, scenario, variant in checked if run.run_id not in done
    ]
    bar = Progress(len(todo), progress)
    failed = 0
    if not todo:
        return SweepResult(table, 0, len(checked), 0, time.perf_counter() - start)
    client, cluster = _client(scheduler, workers)
    futures = []
    try:
        from distributed import as_completed

        for run, scenario, variant in todo:
            log = str(out_dir / "logs" / f"{run.run_id}.mcap") if keep_logs else None
            futures.append(
                client.submit(
                    run_task,
                    run.run_id,
                    run.overrides,
                    scenario,
                    variant,
                    log,
                    key=f"wdpr-run-{sweep.name}-{run.run_id}-{os.getpid()}",
                    pure=False,
                )
            )
        slots = sum(client.nthreads().values())  # runs that can be running at once
        bar.update(min(slots, len(todo)))
        seen: set[str] = set(done)
        for future in as_completed(futures):
            try:
                row = future.result()
            except Exception as exc:
                run_id = future.key.rsplit("-", 2)[-2]
                run = next(r for r, _, _ in todo if r.run_id == run_id)
                row = {
                    "run_id": run_id,
                    **run.overrides,
                    "outcome": "error",
                    "error": f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}",
                }
            if row["run_id"] in seen:
                continue
            seen.add(row["run_id"])
            table.append(row)
            bar.done += 1
            if row.get("outcome") != "completed":
                bar.failed += 1
                failed += 1
            if on_row is not None:
                on_row(row)
            bar.update(max(0, min(len(todo) - bar.done, slots)))
    except KeyboardInterrupt:
        client.cancel(futures)
        raise
    finally:
        table.flush()
        bar.close()
        client.close()
        if cluster is not None:
            cluster.close()
    return SweepResult(
        table, bar.done, len(checked) - len(todo), failed, time.perf_counter() - start
    )
