"""A sweep's figures from its folder alone (results.parquet and sweep.toml): for a 1-D grid the
metric over the swept value, for a 2-D grid a heatmap, for samples a histogram of the metric and
its scatter against each sampled parameter. The claim's bound is drawn where the metric is a
claim's measured value (in a heatmap, a cell above it is framed in red); runs that did not
complete are marked (red x) and counted in the title."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pyarrow.parquet as pq

from orchestrator.sweep.spec import DEFAULT_METRIC

if TYPE_CHECKING:
    from matplotlib.figure import Figure


def _column(rows: list[dict], key: str) -> np.ndarray:
    return np.array(
        [
            r.get(key)
            if isinstance(r.get(key), (int, float)) and not isinstance(r.get(key), bool)
            else math.nan
            for r in rows
        ],
        dtype=float,
    )


def _bound(rows: list[dict], metric: str) -> float | None:
    if not metric.endswith(".measured"):
        return None
    values = [r.get(metric[: -len("measured")] + "bound") for r in rows]
    values = [v for v in values if isinstance(v, float) and math.isfinite(v)]
    return values[0] if values else None


def _marked_at(y: np.ndarray, stopped: np.ndarray) -> np.ndarray:
    """Where a run that did not complete is marked: at its metric if it has one, else at the
    highest metric of the sweep."""
    top = np.nanmax(y) if np.isfinite(y).any() else 0.0
    return np.where(np.isfinite(y[stopped]), y[stopped], top)


def _completed_title(spec: dict, stopped: np.ndarray) -> str:
    """The sweep's name and how many of its runs completed (and the mark of those that did not)."""
    title = f"sweep {spec.get('name', '')}: {(~stopped).sum()} of {len(stopped)} runs completed"
    return title + ("; red x: did not complete" if stopped.any() else "")


def _save(fig: Figure, path: Path, written: list[Path]) -> None:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    written.append(path)


def write_sweep_figures(folder: Path) -> list[Path]:
    rows = pq.read_table(folder / "results.parquet").to_pylist()
    spec = tomllib.loads((folder / "sweep.toml").read_text())
    metric = spec.get("metric", DEFAULT_METRIC)
    grid = list(spec.get("grid", {})) + (["case"] if spec.get("cases") else [])
    sampled = sorted(spec.get("samples", {}).get("parameters", {}))
    y = _column(rows, metric)
    stopped = np.array([r.get("outcome") != "completed" for r in rows])
    bound = _bound(rows, metric)
    written: list[Path] = []
    numeric_grid = [k for k in grid if np.isfinite(_column(rows, k)).any()]
    if len(grid) == 1 and not sampled:
        key = grid[0]
        x = _column(rows, key) if key in numeric_grid else None
        labels = [str(r.get(key)) for r in rows]
        fig, ax = plt.subplots(figsize=(7, 4))
        pos = x if x is not None else np.arange(len(rows))
        order = np.argsort(pos)
        ax.plot(pos[order], y[order], "o-")
        if stopped.any():
            ax.plot(pos[stopped], _marked_at(y, stopped), "rx", ms=10, label="did not complete")
        if x is None:
            ax.set_xticks(pos, labels, rotation=30)
        if bound is not None:
            ax.axhline(bound, color="r", ls="--", lw=1, label="the paper's bound")
        ax.set_xlabel(key)
        ax.set_ylabel(metric)
        ax.set_yscale(
            "log"
            if np.nanmin(y) > 0 and np.nanmax(y) / max(np.nanmin(y), 1e-300) > 100
            else "linear"
        )
        if stopped.any() or bound is not None:
            ax.legend()
        ax.set_title(_completed_title(spec, stopped))
        _save(fig, folder / "sweep_metric.png", written)
    elif len(grid) == 2 and not sampled:
        a, b = grid
        xs = sorted({r.get(a) for r in rows}, key=str)
        ys = sorted({r.get(b) for r in rows}, key=str)
        image = np.full((len(ys), len(xs)), np.nan)
        for r, v, s in zip(rows, y, stopped, strict=True):
            image[ys.index(r.get(b)), xs.index(r.get(a))] = np.nan if s else v
        fig, ax = plt.subplots(figsize=(7, 5))
        finite = image[np.isfinite(image)]
        wide = finite.size and finite.min() > 0 and finite.max() / finite.min() > 100
        # values over decades: a log scale shows them all
        norm = matplotlib.colors.LogNorm() if wide else None
        shown = ax.imshow(image, origin="lower", aspect="auto", cmap="viridis", norm=norm)
        over = 0
        for (row, col), value in np.ndenumerate(image):
            if np.isfinite(value):
                # dark text on the bright end of the colour map, white on the dark end
                red, green, blue, _ = shown.cmap(shown.norm(value))
                light = 0.299 * red + 0.587 * green + 0.114 * blue > 0.5
                ax.text(
                    col,
                    row,
                    f"{value:.3g}",
                    ha="center",
                    va="center",
                    color="k" if light else "w",
                    fontsize=8,
                )
                if bound is not None and value > bound:
                    over += 1
                    ax.add_patch(
                        matplotlib.patches.Rectangle(
                            (col - 0.5, row - 0.5), 1, 1, fill=False, ec="r", lw=2, clip_on=False
                        )
                    )
        fig.colorbar(
            shown, ax=ax, label=metric + (f" (bound {bound:g})" if bound is not None else "")
        )
        for r, s in zip(rows, stopped, strict=True):
            if s:
                ax.plot(xs.index(r.get(a)), ys.index(r.get(b)), "rx", ms=12)
        ax.set_xticks(range(len(xs)), [f"{v:g}" if isinstance(v, float) else str(v) for v in xs])
        ax.set_yticks(range(len(ys)), [f"{v:g}" if isinstance(v, float) else str(v) for v in ys])
        ax.set_xlabel(a)
        ax.set_ylabel(b)
        ax.set_title(
            _completed_title(spec, stopped)
            + (f"; red frame: above the bound ({over})" if over else "")
        )
        _save(fig, folder / "sweep_heatmap.png", written)
    if sampled:
        measured = [
            k
            for k in (rows[0] if rows else {})
            if k.startswith("claims.") and k.endswith(".measured")
        ]
        # the sweep's metric, then every claim's
        metrics = [metric] + [k for k in measured if k != metric]
        fig, axes = plt.subplots(len(metrics), 1, figsize=(7, 2.4 * len(metrics)), squeeze=False)
        for ax, name in zip(axes[:, 0], metrics, strict=True):
            values = _column(rows, name)
            finite = np.isfinite(values) & ~stopped
            ax.hist(values[finite], bins=30)
            line = _bound(rows, name)
            if line is not None:
                ax.axvline(line, color="r", ls="--", lw=1, label="the paper's bound")
                ax.legend(fontsize=8)
            ax.set_xlabel(name)
            ax.set_ylabel("runs")
        axes[0, 0].set_title(
            f"{(~stopped).sum()} completed runs ({stopped.sum()} did not complete)"
        )
        _save(fig, folder / "sweep_histogram.png", written)
        fig, axes = plt.subplots(len(sampled), 1, figsize=(7, 2.6 * len(sampled)), squeeze=False)
        for ax, key in zip(axes[:, 0], sampled, strict=True):
            x = _column(rows, key)
            ax.plot(x[~stopped], y[~stopped], ".", ms=4)
            if stopped.any():
                ax.plot(x[stopped], _marked_at(y, stopped), "rx", label="did not complete")
                ax.legend(fontsize=8)
            if bound is not None:
                ax.axhline(bound, color="r", ls="--", lw=1)
            ax.set_xlabel(key)
            ax.set_ylabel(metric.split(".")[-2] if "." in metric else metric)
        _save(fig, folder / "sweep_scatter.png", written)
    return written
