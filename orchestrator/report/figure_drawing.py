"""How every figure of a report is drawn: matplotlib figures on the Agg canvas (no pyplot), long
lines thinned to their envelope, margins of fixed inches, legends in a row above the axes, PNG
written by orchestrator.report.png, and the garbage collector off meanwhile.

Within :func:`drawing`, a figure of the same layout (rows, columns, size, shared x) as one drawn
before is drawn on that one's canvas, blanked (:func:`subplots`): its axes and their ticks are
made once. A new matplotlib axes costs more to make than to draw on (its ticks are made tick
by tick, each of five artists); making them was a third of the figures' time. The pixels are
those of a new figure (tests/orchestrator/test_figure_canvases.py draws all 15 in one order and
in the other, each after another of its layout, and compares each with a new figure's).

Lines of more than PLOT_POINTS samples are drawn through :func:`plot`, which keeps each
bucket's first, lowest, highest and last sample (in time order): the figure, 880 pixels wide,
looks the same, peaks included, and a 10 s run's figures take less time (20,000 samples a
line at 0.5 ms).
"""

from __future__ import annotations

import contextlib
import contextvars
import gc
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from orchestrator.report.png import write_png

if TYPE_CHECKING:
    from matplotlib.axes import Axes

UNITS = ("m", "m", "m", "rad", "rad", "rad")
MARGIN_LEFT_IN, MARGIN_RIGHT_IN, MARGIN_BOTTOM_IN, MARGIN_TOP_IN = 1.1, 0.25, 0.55, 0.4
LEGEND_ROW_IN = 0.4  # the row of a legend, between the title and the axes (legend_above)
PLOT_POINTS = 4000
DPI = 110
SOFTWARE = f"wdpr-cosim (matplotlib {matplotlib.__version__})"
BUCKETS = 1000


Layout = tuple[int, int, tuple[float, float], bool]  # rows, columns, size (in), shared x

# within drawing(): the canvas of each layout drawn so far, for the next figure of that layout
_canvases: contextvars.ContextVar[dict[Layout, tuple[Figure, Any]] | None] = contextvars.ContextVar(
    "canvases", default=None
)


def subplots(
    nrows: int = 1, ncols: int = 1, figsize: tuple[float, float] = (8, 4), sharex: bool = False
) -> tuple[Figure, Any]:
    """A figure on the Agg canvas and its axes, as pyplot.subplots gives them, without pyplot:
    nothing here is shown, and closing a pyplot figure runs a garbage collection. The 15
    figures took 1.85 s against 2.11 s through pyplot (2026-12-23, medians of 5 alternating
    passes in one process, the same pixels). Within :func:`drawing`, the canvas of the last
    figure of this layout, blanked, if it can be (see the module docstring)."""
    canvases = _canvases.get()
    layout: Layout = (nrows, ncols, (float(figsize[0]), float(figsize[1])), sharex)
    if canvases is not None and layout in canvases:
        fig, ax = canvases[layout]
        if _blank(fig, nrows * ncols):
            return fig, ax
    fig = Figure(figsize=figsize)
    FigureCanvasAgg(fig)
    made = fig, fig.subplots(nrows, ncols, sharex=sharex)
    if canvases is not None:
        canvases[layout] = made
    return made


def _blank(fig: Figure, n_axes: int) -> bool:
    """Take from ``fig`` what a figure function adds (lines, collections, patches, texts,
    images, legends, titles, axis labels, limits set, the colour cycle's place); False, leaving
    it as it is, if it holds more than that changes back (axes added, a figure legend or text,
    a scale other than linear): then a new figure is made."""
    if len(fig.axes) != n_axes or fig.legends or fig.texts or fig.images:
        return False
    if any(ax.get_xscale() != "linear" or ax.get_yscale() != "linear" for ax in fig.axes):
        return False
    for ax in fig.axes:
        for artist in (*ax.lines, *ax.collections, *ax.patches, *ax.texts, *ax.images):
            artist.remove()
        if ax.legend_ is not None:
            ax.legend_.remove()
        for loc in ("left", "center", "right"):
            ax.set_title("", loc=loc)
        ax.set_xlabel("")
        ax.set_ylabel("")
        ax.relim()
        ax.set_autoscale_on(True)
        ax.set_prop_cycle(None)
    return True


def envelope(y: np.ndarray) -> np.ndarray:
    """Indices of each bucket's first, lowest, highest and last sample, in order (the samples
    past the last whole bucket are all kept; a non-finite sample is kept where it is)."""
    n = len(y)
    size = n // BUCKETS
    whole = size * BUCKETS
    buckets = np.where(np.isfinite(y[:whole]), y[:whole], 0.0).reshape(BUCKETS, size)
    starts = np.arange(BUCKETS) * size
    keep = [
        starts,
        starts + size - 1,
        starts + np.argmin(buckets, axis=1),
        starts + np.argmax(buckets, axis=1),
        np.arange(whole, n),
        np.flatnonzero(~np.isfinite(y)),
    ]
    return np.unique(np.concatenate(keep))


def plot(ax: Axes, t: np.ndarray, y: np.ndarray, *args: Any, **kwargs: Any) -> None:
    """ax.plot(t, y, ...) with long lines thinned to their envelope (see the module docstring);
    a 2-D y is one line a column, as ax.plot draws it."""
    if len(t) <= PLOT_POINTS:
        ax.plot(t, y, *args, **kwargs)
        return
    columns = y.reshape(len(t), -1)
    for c in range(columns.shape[1]):
        idx = envelope(columns[:, c])
        ax.plot(
            t[idx],
            columns[idx, c],
            *args,
            **(kwargs if c == 0 else {k: v for k, v in kwargs.items() if k != "label"}),
        )


def over_time(ax: Axes, title: str, ylabel: str | None = None) -> None:
    """The labels of axes drawn against time: t (s) below, ``ylabel`` beside, ``title`` above."""
    ax.set_xlabel("t (s)")
    if ylabel is not None:
        ax.set_ylabel(ylabel)
    ax.set_title(title)


def legend_above(
    ax: Axes, labels: Sequence[str] | None = None, fontsize: float | None = None
) -> None:
    """The legend of ``ax`` (its labelled lines, or its first lines named by ``labels``) in one
    row centred above it, between it and its title, which moves up (:func:`save` leaves the
    room in a figure with a legend). Inside the axes a legend covered lines wherever it went:
    at upper right the peaks of x in Figures 6, 10 and 17, and where matplotlib's 'best' put it,
    Figure 10's first second, where the network learns (and 'best' costs a search of every
    line's points, 10 ms a figure). No legend where no line has a label (Figure 8 of a run
    that holds every axis still)."""
    if labels is None:
        handles, names = ax.get_legend_handles_labels()
    else:
        handles, names = list(ax.lines[: len(labels)]), list(labels)[: len(ax.lines)]
    if not handles:
        return
    ax.legend(
        handles,
        names,
        loc="lower center",
        bbox_to_anchor=(0.5, 1.0),
        ncol=len(handles),
        frameon=False,
        fontsize=fontsize,
    )
    ax.set_title(ax.get_title(), pad=LEGEND_ROW_IN * 72)


def save(fig: Figure, folder: Path, name: str) -> list[Path]:
    """The figure as PNG, with margins of fixed inches (room for the tick labels, the axis
    label and the title, and in a figure with a legend for its row: :func:`legend_above`;
    ``tight_layout`` would measure every text first: a third of a figure's time), written by
    orchestrator.report.png (rows unfiltered, zlib level 1: a figure's PNG in 3 ms instead of
    Pillow's 12, and smaller). Returns [the file]."""
    width, height = fig.get_size_inches()
    legend_row = any(ax.get_legend() is not None for ax in fig.axes)
    top_in = MARGIN_TOP_IN + (LEGEND_ROW_IN if legend_row else 0.0)
    fig.subplots_adjust(
        left=MARGIN_LEFT_IN / width,
        right=1 - MARGIN_RIGHT_IN / width,
        bottom=MARGIN_BOTTOM_IN / height,
        top=1 - top_in / height,
        hspace=0.3,
    )
    path = folder / name
    fig.set_dpi(DPI)
    fig.canvas.draw()
    write_png(path, np.asarray(fig.canvas.buffer_rgba()), DPI, SOFTWARE)  # type: ignore[attr-defined]
    return [path]


@contextlib.contextmanager
def drawing() -> Iterator[None]:
    """What the figures are drawn in: titles at a fixed height (the height matplotlib puts them
    at when no tick label is above the axes, as here; else it measures the axes' tick labels for
    each title: 6 % of the figures' time, the same pixels), and no garbage collection (a figure
    makes thousands of objects, and each collection of the oldest generation walks the whole
    heap: 1.72 s against 1.92 s for the 15 figures, medians of 7 alternating passes, 2026-12-23;
    their cycles, 35 MB at most for all 15, are collected once it ends), and each layout's
    canvas kept for the next figure of that layout (see the module docstring)."""
    was_enabled = gc.isenabled()
    gc.disable()
    token = _canvases.set({})
    try:
        with matplotlib.rc_context({"axes.titley": 1.0}):
            yield
    finally:
        _canvases.reset(token)
        if was_enabled:
            gc.enable()


def warm_up() -> None:
    """Draw a small figure and drop it: matplotlib's first draw loads the fonts and the backend
    (a third of a second on this machine), for a process that draws later."""
    fig, ax = subplots(figsize=(2, 1))
    ax.plot([0.0, 1.0], [0.0, 1.0])
    ax.set_title("t (s)")
    fig.canvas.draw()
