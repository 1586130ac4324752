"""The reading study of section 5: runs sweeps/paper-readings.toml (the default reading and,
one at a time, each other reading of what the paper leaves open) and prints its table in
markdown, as docs/reproduction.md has it.

    python scripts/reading_study.py                     # run the sweep, then print the table
    python scripts/reading_study.py --from DIR          # the table of a sweep folder already run
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from orchestrator.sweep.runner import run_sweep  # noqa: E402
from orchestrator.sweep.spec import load_sweep  # noqa: E402

COMP = "claims.compensation_relative_error_after_0_02_s"


def _f(value, digits: int = 3) -> str:
    return (
        "-"
        if value is None or (isinstance(value, float) and math.isnan(value))
        else f"{value:.{digits}g}"
    )


def _claim(row: dict, name: str, digits: int = 3) -> str:
    measured, met = row.get(f"claims.{name}.measured"), row.get(f"claims.{name}.met")
    if measured is None or (isinstance(measured, float) and math.isnan(measured)):
        return "-"
    return f"{_f(measured, digits)} {'met' if met else '**not**'}"


def table(folder: Path, sweep_path: Path) -> list[str]:
    order = {r.overrides.get("case"): i for i, r in enumerate(load_sweep(sweep_path).runs)}
    rows = sorted(
        pq.read_table(folder / "results.parquet").to_pylist(),
        key=lambda r: order.get(r["case"], 1e9),
    )
    lines = [
        (
            "| reading | outcome | pose rel. % | rate rel. % | comp. error after 0.02 s | comp. in band from (s) "
            "| torque peak N.mm | min tension N (share < 0 or slack) | claims met |"
        ),
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        outcome = (
            "completed"
            if r["outcome"] == "completed"
            else f"stopped at {_f(r.get('stopped_at_s'))} s"
        )
        slack = r.get("tension.share_of_time_slack_or_negative", math.nan)
        tension = f"{_f(r.get('tension.min_N'))} ({_f(100 * slack, 2)} %)"
        met = (
            f"{int(r['claims_met'])} of {int(r['claims_of'])}"
            if isinstance(r.get("claims_met"), float) and math.isfinite(r["claims_met"])
            else "-"
        )
        lines.append(
            f"| {r['case']} | {outcome} | {_claim(r, 'pose_relative_error')} | {_claim(r, 'pose_rate_relative_error')} "
            f"| {_claim(r, 'compensation_relative_error_after_0_02_s')} | {_f(r.get(COMP + '.holds_from_s'))} "
            f"| {_claim(r, 'motor_torques_below_the_rated_torque', 4)} | {tension} | {met} |"
        )
    return lines


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--from", dest="folder", type=Path, help="a folder of this sweep already run"
    )
    parser.add_argument("--workers", type=int, default=None)
    args = parser.parse_args()
    sweep_path = REPO / "sweeps" / "paper-readings.toml"
    folder = args.folder
    if folder is None:
        folder = REPO / "results" / f"paper-readings-{time.strftime('%Y%m%d-%H%M%S')}"
        result = run_sweep(load_sweep(sweep_path), folder, workers=args.workers)
        print(f"{result.ran} runs in {result.wall_s:.1f} s -> {folder}\n", file=sys.stderr)
    print("\n".join(table(folder, sweep_path)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
