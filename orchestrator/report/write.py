"""A run's report from its log alone: metrics.json, the figures, and CSV export."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from orchestrator.log.reader import read_run
from orchestrator.report.figures import write_figures
from orchestrator.report.metrics import compute_metrics


def write_report(mcap_path: Path, out_dir: Path) -> tuple[dict, list[Path]]:
    run = read_run(Path(mcap_path))
    metrics = compute_metrics(run)
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "metrics.json").write_text(json.dumps(metrics, indent=2, allow_nan=True) + "\n")
    return metrics, write_figures(run, out_dir)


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
