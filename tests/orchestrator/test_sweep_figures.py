"""A sweep's figures from its folder alone: results.parquet written with pyarrow, read back by
`write_sweep_figures`, the PNGs opened with Pillow."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from PIL import Image

from orchestrator.sweep.figures import _completed_title, _marked_at, write_sweep_figures

METRIC = "claims.pose_relative_error.measured"


def _folder(tmp_path: Path, spec: str, rows: list[dict]) -> Path:
    folder = tmp_path / "sweep"
    folder.mkdir(parents=True)
    (folder / "sweep.toml").write_text(
        f'name = "t"\nscenario = "paper-6dof"\nmetric = "{METRIC}"\n{spec}'
    )
    pq.write_table(pa.Table.from_pylist(rows), folder / "results.parquet")
    return folder


def _pixels(path: Path) -> np.ndarray:
    with Image.open(path) as image:
        return np.asarray(image.convert("RGB")).astype(int)


def _red(pixels: np.ndarray) -> int:
    """How many pixels are pure red, as the frame of a cell above the bound is."""
    return int(((pixels[..., 0] > 200) & (pixels[..., 1] < 60) & (pixels[..., 2] < 60)).sum())


def _row(outcome: str, value: float | None, **swept: float) -> dict:
    return {
        "outcome": outcome,
        METRIC: value,
        "claims.pose_relative_error.bound": 5.0,
        **swept,
    }


def test_a_two_dimensional_grid_gives_a_heatmap_with_the_runs_above_the_bound_framed(tmp_path):
    rows = [
        _row("completed", 0.01 * (1 + i + 2 * j), a=float(i), b=float(j))
        for i in range(2)
        for j in range(2)
    ]
    rows[3][METRIC] = 7.0  # above the bound of 5
    folder = _folder(tmp_path, "[grid]\na = [0.0, 1.0]\nb = [0.0, 1.0]\n", rows)
    (path,) = write_sweep_figures(folder)
    assert path.name == "sweep_heatmap.png"
    assert _red(_pixels(path)) > 100  # the framed cell's outline
    rows[3][METRIC] = 0.05
    folder = _folder(tmp_path / "under", "[grid]\na = [0.0, 1.0]\nb = [0.0, 1.0]\n", rows)
    assert _red(_pixels(write_sweep_figures(folder)[0])) == 0


@pytest.mark.parametrize(
    ("spec", "names"),
    [
        ("[grid]\na = [0.0, 1.0, 2.0]\n", ["sweep_metric.png"]),
        (
            '[samples]\nn = 3\nseed = 1\n[samples.parameters.a]\ndistribution = "uniform"\nlow = 0.0\nhigh = 2.0\n',
            ["sweep_histogram.png", "sweep_scatter.png"],
        ),
    ],
)
def test_a_line_and_a_sampled_sweep_draw_their_figures_with_or_without_runs_that_stopped(
    tmp_path, spec, names
):
    for stopped in (False, True):
        rows = [_row("completed", 0.1 * (1 + i), a=float(i)) for i in range(3)]
        if stopped:
            rows[1] = _row("failed", None, a=1.0)
        folder = _folder(tmp_path / str(stopped), spec, rows)
        assert [p.name for p in write_sweep_figures(folder)] == names
        assert all(_pixels(folder / name).shape[1] > 500 for name in names)


def test_the_title_counts_the_completed_runs_and_marks_those_that_stopped_only_if_any():
    assert (
        _completed_title({"name": "g"}, np.array([False, False]))
        == "sweep g: 2 of 2 runs completed"
    )
    assert _completed_title({"name": "g"}, np.array([False, True])).endswith(
        "1 of 2 runs completed; red x: did not complete"
    )
    y = np.array([0.5, np.nan, 2.0])
    # a stopped run with no metric is marked at the sweep's highest
    assert _marked_at(y, np.array([False, True, True])).tolist() == [2.0, 2.0]
