"""``wdpr-cosim sweep SWEEP.toml`` and ``wdpr-cosim sweep-report DIR``."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from orchestrator.commands.run_summary import counted
from wdpr.errors import WdprError


def _positive(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: must be an integer >= 1")
    return value


def add_parsers(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "sweep",
        help="many runs of a scenario on Dask: a grid and/or random samples (sweeps/*.toml)",
    )
    p.add_argument("sweep", type=Path, help="sweep file (.toml); see orchestrator/sweep/spec.py")
    p.add_argument(
        "--scheduler", help="a running Dask scheduler, tcp://HOST:PORT (default: a local cluster)"
    )
    p.add_argument(
        "--workers",
        type=_positive,
        help="local cluster: worker processes (default: the machine's cores)",
    )
    p.add_argument("--out", type=Path, help="output folder (default results/sweep-<name>-<time>/)")
    p.add_argument("--max-runs", type=_positive, help="only the first N runs of the sweep")
    p.add_argument(
        "--resume", action="store_true", help="run only the runs that --out's results.parquet lacks"
    )
    p.add_argument(
        "--keep-logs", action="store_true", help="write each run's MCAP log to --out/logs/"
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(handler=sweep)
    r = sub.add_parser("sweep-report", help="summary and figures of a sweep's folder")
    r.add_argument("folder", type=Path)
    r.set_defaults(handler=sweep_report)


def _report(folder: Path, metric: str, swept: list[str]) -> list[str]:
    import pyarrow.parquet as pq

    from orchestrator.sweep.figures import write_sweep_figures
    from orchestrator.sweep.summary import summary_lines

    rows = pq.read_table(folder / "results.parquet").to_pylist()
    lines = summary_lines(rows, metric, swept)
    (folder / "summary.txt").write_text("\n".join(lines) + "\n")
    figures = write_sweep_figures(folder)
    return [
        *lines,
        f"wrote {folder / 'results.parquet'}, {folder / 'summary.txt'} and "
        + counted(len(figures), "figure"),
    ]


def sweep(args: argparse.Namespace) -> int:
    from orchestrator.sweep.runner import run_sweep
    from orchestrator.sweep.spec import load_sweep

    spec = load_sweep(args.sweep)
    out = args.out or Path("results") / f"sweep-{spec.name}-{time.strftime('%Y%m%d-%H%M%S')}"
    n = min(len(spec.runs), args.max_runs or len(spec.runs))
    where = args.scheduler or f"a local cluster of {args.workers or 'one worker a core'}"
    print(f"sweep {spec.name}: {n} runs of {Path(spec.scenario).name} on {where} -> {out}")
    try:
        result = run_sweep(
            spec,
            out,
            args.scheduler,
            args.workers,
            args.max_runs,
            args.resume,
            args.keep_logs,
            not args.quiet,
        )
    except KeyboardInterrupt:
        print(
            f"  interrupted: the finished runs are in {out / 'results.parquet'}; --resume runs the rest"
        )
        return 130
    print(
        f"  {result.ran} runs in {result.wall_s:.1f} s ({result.failed} did not complete)"
        + (f", {result.skipped} already done" if result.skipped else "")
    )
    for line in _report(out, spec.metric, spec.swept_keys):
        print(line)
    return 0


def sweep_report(args: argparse.Namespace) -> int:
    import tomllib

    folder = args.folder
    if not (folder / "results.parquet").exists() or not (folder / "sweep.toml").exists():
        raise WdprError(f"{folder}: not a sweep folder (it needs results.parquet and sweep.toml)")
    spec = tomllib.loads((folder / "sweep.toml").read_text())
    from orchestrator.sweep.spec import DEFAULT_METRIC

    swept = (
        list(spec.get("grid", {}))
        + (["case"] if spec.get("cases") else [])
        + sorted(spec.get("samples", {}).get("parameters", {}))
    )
    for line in _report(folder, spec.get("metric", DEFAULT_METRIC), swept):
        print(line)
    return 0
