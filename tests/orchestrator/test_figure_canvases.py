"""A figure drawn on the canvas of one of its layout drawn before (within ``drawing()``) has the
pixels of the same figure drawn on a new canvas, whether the figure before it was the one
before it or the one after it in the report's order."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from orchestrator.cosim.run import run_scenario
from orchestrator.cosim.scenario import load_scenario
from orchestrator.log.reader import read_run
from orchestrator.log.writer_process import join_exited_writers
from orchestrator.report import figure_drawing
from orchestrator.report.figure_drawing import drawing, legend_above, subplots
from orchestrator.report.figures import HALVES
from orchestrator.report.metrics import compute_metrics
from tests.orchestrator.conftest import short_scenario

EVERY_FIGURE = [draw for section in HALVES.values() for half in section for draw in half]


@pytest.fixture(scope="module")
def run(built_fmus, tmp_path_factory):
    folder = tmp_path_factory.mktemp("canvases")
    scenario = load_scenario(short_scenario(folder, "paper-6dof", built_fmus, stop_time_s=0.2))
    data = read_run(run_scenario(scenario, folder / "run.mcap").mcap_path)
    join_exited_writers()
    compute_metrics(data)
    return data


def _pixels(paths) -> dict[str, np.ndarray]:
    return {p.name: np.asarray(Image.open(p)) for p in paths}


def test_each_figure_after_another_of_its_layout_has_the_pixels_of_a_new_one(run, tmp_path):
    for folder in ("new", "reused"):
        (tmp_path / folder).mkdir()
    new = {}
    for draw in EVERY_FIGURE:  # each on a canvas of its own
        with drawing():
            new |= _pixels(draw(run, tmp_path / "new"))
    assert len(new) == 15
    for order in (EVERY_FIGURE, EVERY_FIGURE[::-1]):  # each after the one before and after it
        reused = {}
        with drawing():
            for draw in order:
                reused |= _pixels(draw(run, tmp_path / "reused"))
        assert reused.keys() == new.keys()
        for name, pixels in reused.items():
            assert np.array_equal(pixels, new[name]), name


def test_within_drawing_a_layout_is_drawn_again_on_its_canvas_and_a_changed_one_is_not():
    with drawing():
        fig, ax = subplots()
        ax.plot([0.0, 1.0], [2.0, 3.0])
        ax.set_ylim(0.0, 10.0)
        again, ax_again = subplots()
        assert again is fig and ax_again is ax
        assert not ax.lines and ax.get_autoscaley_on()
        assert subplots(3, 1, figsize=(8, 6.6), sharex=True)[0] is not fig
        ax.twinx()  # an axes more than the layout: not blanked back, so a new figure
        assert subplots()[0] is not fig
    assert subplots()[0] is not subplots()[0]  # outside drawing(): always a new figure
    assert figure_drawing._canvases.get() is None


def test_a_legend_goes_above_its_axes_and_none_is_made_without_labelled_lines():
    fig, ax = subplots()
    ax.plot([0.0, 1.0], [0.0, 1.0], label="a")
    ax.plot([0.0, 1.0], [1.0, 0.0], label="b")
    ax.set_title("two lines")
    legend_above(ax)
    fig.canvas.draw()
    legend = ax.get_legend().get_window_extent()
    frame = ax.get_window_extent()
    assert legend.y0 >= frame.y1  # above the axes, not on their lines
    assert ax.title.get_window_extent().y0 >= legend.y1  # the title above the legend
    bare, bare_ax = subplots()
    bare_ax.plot([0.0, 1.0], [0.0, 1.0])  # no label
    bare_ax.set_title("one line")
    legend_above(bare_ax)
    bare.canvas.draw()
    assert bare_ax.get_legend() is None and bare_ax.get_title() == "one line"
