"""A run's report from its log alone: metrics.json, the figures, and CSV export."""

from __future__ import annotations

import csv
import json
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from orchestrator.log.reader import read_run
from orchestrator.report.metrics import compute_metrics

if TYPE_CHECKING:
    from orchestrator.report.figure_processes import FigureWorker


def write_report(
    mcap_path: Path,
    out_dir: Path,
    worker: FigureWorker | None = None,
    figures: bool = True,
    on_metrics: Callable[[dict], None] | None = None,
    every_figure: bool = False,
) -> tuple[dict, list[Path]]:
    """metrics.json and, if ``figures``, the figures (those of the paper's section that judges
    the run, or with ``every_figure`` both sections', orchestrator.report.figures): by
    ``worker`` (forked before, see orchestrator.report.figure_processes) or by this process and
    a child forked now.
    ``on_metrics`` gets the metrics once metrics.json is written, before the figures are drawn
    (a command prints its summary then: the figures take most of a report's time)."""
    run = read_run(Path(mcap_path))
    metrics = compute_metrics(run)
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "metrics.json").write_text(json.dumps(metrics, indent=2, allow_nan=True) + "\n")
    if on_metrics is not None:
        on_metrics(metrics)
    if not figures:
        return metrics, []
    if worker is not None:
        return metrics, worker.draw(run, out_dir, every_figure)
    from orchestrator.report.figures import write_figures  # matplotlib

    return metrics, write_figures(run, out_dir, every_figure)


def export_csv(mcap_path: Path, out_dir: Path) -> tuple[list[Path], bool, float | None]:
    """One CSV per topic: column t, then one column per scalar (arrays as name[1], name[2], ...).
    Returns the files, whether the log was complete, and the last time it holds."""
    run = read_run(Path(mcap_path))
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for topic, fields in run.topics.items():
        names, columns = [], []
        for name, values in fields.items():
            if values.ndim == 1:
                names.append(name)
                columns.append(values)
            else:
                names += [f"{name}[{i + 1}]" for i in range(values.shape[1])]
                columns += list(values.T)
        path = out_dir / (topic.strip("/").replace("/", "_") + ".csv")
        with open(path, "w", newline="") as f:
            writer = csv.writer(f)
            writer.writerow(names)
            writer.writerows(np.column_stack(columns).tolist())
        written.append(path)
    return written, run.complete, run.reaches_s()
