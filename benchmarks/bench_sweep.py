"""Throughput of `wdpr-cosim sweep` on this machine: a 24-run sweep of 2 s runs of the default
scenario (a grid over the adaptation rate) with 1 and with 2 local workers, against the same
runs done one after the other in this process without a log (run_scenario(..., None)).

Printed per configuration: runs per minute over the whole sweep (cluster start and each
worker's first run included), the fixed start (from the call to the first finished run), and
runs per minute in the steady state (first to last finished run); then the ratio 2 workers / 1
and the per-run overhead of a sweep run against the same run in-process, with the same work
(the run kept in memory, then its metrics and claims, as a sweep task does):

    overhead = (steady seconds per run per worker) / (in-process seconds per run) - 1

Targets (issue 18): 2 workers >= 1.8 x the throughput of 1; per-run overhead <= 10 %.
The runs take turns within each repeat; medians over the repeats.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from orchestrator.cosim.run import run_scenario  # noqa: E402
from orchestrator.report.metrics import compute_metrics  # noqa: E402
from orchestrator.sweep.runner import run_sweep  # noqa: E402
from orchestrator.sweep.runs import check_runs  # noqa: E402
from orchestrator.sweep.spec import load_sweep  # noqa: E402

RUNS = 24
SWEEP = f"""name = "bench"
scenario = "paper-6dof"
[set]
stop_time_s = 2.0
[grid]
"components.controller.parameters.gamma" = {[float(100 + 10 * i) for i in range(RUNS)]}
"""


def timed_sweep(sweep, workers: int) -> tuple[float, float, float]:
    """(whole sweep s, start to the first finished run s, first to last finished run s)."""
    finished: list[float] = []
    with tempfile.TemporaryDirectory() as folder:
        start = time.perf_counter()
        run_sweep(
            sweep,
            Path(folder) / "out",
            workers=workers,
            progress=False,
            on_row=lambda row: finished.append(time.perf_counter()),
        )
        whole = time.perf_counter() - start
    return whole, finished[0] - start, finished[-1] - finished[0]


def in_process(sweep) -> tuple[float, float]:
    """(seconds per run with its metrics, of which the metrics), the sweep's runs one after the
    other in this process, kept in memory (after one to warm up)."""
    checked = check_runs(sweep)
    run_scenario(checked[0][1], None, checked[0][2])
    start, metrics_s = time.perf_counter(), 0.0
    for _, scenario, variant in checked:
        result = run_scenario(scenario, None, variant)
        assert result.error is None, result.error
        before = time.perf_counter()
        compute_metrics(result.run_data)
        metrics_s += time.perf_counter() - before
    return (time.perf_counter() - start) / len(checked), metrics_s / len(checked)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "bench.toml"
        path.write_text(SWEEP)
        sweep = load_sweep(path)
        results: dict[str, list] = {"1": [], "2": [], "in-process": []}
        for _ in range(args.repeats):
            results["in-process"].append(in_process(sweep))
            for workers in (1, 2):
                results[str(workers)].append(timed_sweep(sweep, workers))
    per_run = statistics.median(r[0] for r in results["in-process"])
    metrics_s = statistics.median(r[1] for r in results["in-process"])
    print(f"{RUNS} runs of 2 s (paper-6dof), medians of {args.repeats} repeats")
    print(
        f"  in-process, no log       : {per_run:6.3f} s a run with its metrics ({metrics_s:.3f} s of it), "
        f"{60 / per_run:6.1f} runs/min"
    )
    steady = {}
    for workers in (1, 2):
        whole = statistics.median(r[0] for r in results[str(workers)])
        first = statistics.median(r[1] for r in results[str(workers)])
        steady[workers] = statistics.median(r[2] / (RUNS - 1) for r in results[str(workers)])
        print(
            f"  sweep, {workers} worker{'s' if workers > 1 else ' '}         : {60 * RUNS / whole:6.1f} runs/min whole "
            f"({whole:5.1f} s), first run after {first:4.1f} s, steady {60 / steady[workers]:6.1f} runs/min"
        )
    print(
        f"  throughput 2 / 1 workers : {steady[1] / steady[2]:.2f} steady (target >= 1.8), "
        f"{statistics.median(r[0] for r in results['1']) / statistics.median(r[0] for r in results['2']):.2f} whole"
    )
    print(
        f"  per-run overhead         : {100 * (steady[1] / per_run - 1):+.1f} % with 1 worker, "
        f"{100 * (2 * steady[2] / per_run - 1):+.1f} % a worker with 2 (target <= 10 %)"
    )


if __name__ == "__main__":
    main()
