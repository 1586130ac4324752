"""What a user waits for: the whole `wdpr-cosim run` command, `wdpr-cosim report` of its log,
and the log reader's bulk read-back.

    python benchmarks/bench_report.py [--repeats 3] [--scenario paper-6dof]

- "run, whole command": `wdpr-cosim run SCENARIO --quiet` in a fresh process, start to exit,
  warm (the FMUs built and their kernels cached by a first run, which is not counted);
- "report, whole command": `wdpr-cosim report RUN.mcap` of that run's log in a fresh process
  (the figures of the paper's section that judges the run: 6-13 for paper-6dof), and the same
  with `--all-figures` (both sections', 15 for paper-6dof: what the report drew before
  2026-12-23's evening);
- "report in a warm process": `orchestrator.report.write.write_report` again in this process
  (what the run command spends on its report after the simulation);
- "figures, one process": the two halves that the report's two figure processes draw
  (`orchestrator.report.figures.first_half` and `second_half`), one after the other in this
  process: the CPU the figures take, and how evenly it is split; for the section's figures and
  for all;
- "--no-figures": the same two commands with metrics.json and the summary only (no PNG, no
  matplotlib): what the figures cost is the difference;
- "bulk read": `orchestrator.log.reader.read_run` of the log in this process, messages of the
  signal topics a second: the protobuf log (read by its message indexes, in numpy), the same
  log by the compiled reader alone, and the same run logged in JSON (the compiled reader).
Medians of the repeats (this shared 2-core machine varies by 30 % from hour to hour).
Targets (issue 20): run <= 3 s, report of a 10 s log <= 1 s, read-back >= 2 million messages/s.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]


def _command(*args: str) -> float:
    start = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-m", "orchestrator.commands.cli", *args],
        cwd=REPO,
        capture_output=True,
        text=True,
    )
    elapsed = time.perf_counter() - start
    if done.returncode != 0:
        raise SystemExit(f"wdpr-cosim {' '.join(args)} exited {done.returncode}: {done.stderr}")
    return elapsed


def _read_rate(path: Path, repeats: int, compiled: bool = False) -> tuple[float, int]:
    """Messages a second of read_run (compiled: of orchestrator.log.scan's reader alone)."""
    from orchestrator.log.reader import read_run
    from orchestrator.log.scan import read_topics

    def read(p: Path) -> dict:
        return read_topics(p, "/foxglove")[0] if compiled else read_run(p).topics  # type: ignore[index]

    read(path)  # kernels loaded, caches warm
    times, count = [], 0
    for _ in range(repeats):
        start = time.perf_counter()
        topics = read(path)
        times.append(time.perf_counter() - start)
        count = sum(len(fields["t"]) for fields in topics.values())
    return count / float(np.median(times)), count


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--scenario", default="paper-6dof")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        _command("run", args.scenario, "--quiet", "--out", str(folder / "warm"))
        runs = [
            _command("run", args.scenario, "--quiet", "--out", str(folder / f"r{i}"))
            for i in range(args.repeats)
        ]
        bare_runs = [
            _command(
                "run", args.scenario, "--quiet", "--no-figures", "--out", str(folder / f"b{i}")
            )
            for i in range(args.repeats)
        ]
        log = folder / "r0" / "run.mcap"
        reports = [
            _command("report", str(log), "--out", str(folder / f"report{i}"))
            for i in range(args.repeats)
        ]
        all_reports = [
            _command("report", str(log), "--all-figures", "--out", str(folder / f"all{i}"))
            for i in range(args.repeats)
        ]
        bare_reports = [
            _command("report", str(log), "--no-figures", "--out", str(folder / f"bare{i}"))
            for i in range(args.repeats)
        ]
        from orchestrator.report.write import write_report

        write_report(log, folder / "warm-report")
        in_process = []
        for i in range(args.repeats):
            start = time.perf_counter()
            write_report(log, folder / f"in-process{i}")
            in_process.append(time.perf_counter() - start)
        halves = _figure_halves(log, folder / "halves", args.repeats, False)
        all_halves = _figure_halves(log, folder / "all-halves", args.repeats, True)
        rate, count = _read_rate(log, args.repeats)
        compiled_rate, _ = _read_rate(log, args.repeats, compiled=True)
        json_log = folder / "json" / "run.mcap"
        _json_run(args.scenario, json_log)
        json_rate, _ = _read_rate(json_log, args.repeats)
        print(f"{args.scenario}: medians of {args.repeats}")
        print(
            f"  run, whole command        : {np.median(runs):5.2f} s  "
            f"({min(runs):.2f} .. {max(runs):.2f}; target <= 3 s)"
        )
        print(
            f"  report, whole command     : {np.median(reports):5.2f} s  "
            f"({min(reports):.2f} .. {max(reports):.2f}; target <= 1 s; log of "
            f"{log.stat().st_size / 1e6:.1f} MB)"
        )
        print(
            f"  report, --all-figures     : {np.median(all_reports):5.2f} s  "
            f"({min(all_reports):.2f} .. {max(all_reports):.2f}; "
            f"{len(list((folder / 'all0').glob('*.png')))} figures against "
            f"{len(list((folder / 'report0').glob('*.png')))})"
        )
        print(f"  report in a warm process  : {np.median(in_process):5.2f} s")
        for label, (first, second) in (("", halves), (", all", all_halves)):
            print(
                f"  figures, one process{label:<5}: {first + second:5.2f} s  (the two figure "
                f"processes' halves {first:.2f} and {second:.2f} s)"
            )
        print(
            f"  run, --no-figures         : {np.median(bare_runs):5.2f} s  "
            f"({min(bare_runs):.2f} .. {max(bare_runs):.2f}; the figures take the rest)"
        )
        print(
            f"  report, --no-figures      : {np.median(bare_reports):5.2f} s  "
            f"({min(bare_reports):.2f} .. {max(bare_reports):.2f})"
        )
        print(
            f"  bulk read, protobuf log   : {rate / 1e6:5.2f} million messages/s "
            f"({count} messages; target >= 2)"
        )
        print(
            f"  bulk read, compiled reader: {compiled_rate / 1e6:5.2f} million messages/s "
            "(the same log, orchestrator.log.scan: what JSON logs and logs cut short take)"
        )
        print(
            f"  bulk read, the same in JSON: {json_rate / 1e6:5.2f} million messages/s "
            f'(log_encoding = "json", {json_log.stat().st_size / 1e6:.1f} MB)'
        )


def _figure_halves(log: Path, folder: Path, repeats: int, every: bool) -> tuple[float, float]:
    """Medians of the time of each half of the figures (``every``: both sections'), drawn in
    this process."""
    from orchestrator.log.reader import read_run
    from orchestrator.report import figures
    from orchestrator.report.figure_drawing import warm_up
    from orchestrator.report.metrics import compute_metrics

    run = read_run(log)
    compute_metrics(run)  # the series the figures share
    folder.mkdir()
    warm_up()
    first, second = [], []
    for _ in range(repeats):
        start = time.perf_counter()
        figures.first_half(run, folder, every)
        middle = time.perf_counter()
        figures.second_half(run, folder, every)
        first.append(middle - start)
        second.append(time.perf_counter() - middle)
    return float(np.median(first)), float(np.median(second))


def _json_run(scenario_name: str, path: Path) -> None:
    import contextlib
    import dataclasses

    from orchestrator.cosim.run import run_scenario
    from orchestrator.cosim.scenario import load_scenario

    scenario = dataclasses.replace(load_scenario(scenario_name), log_encoding="json")
    with contextlib.suppress(Exception):
        run_scenario(scenario, path)


if __name__ == "__main__":
    main()
