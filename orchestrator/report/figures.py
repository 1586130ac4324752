"""PNG figures of a run that correspond to the paper's Figures 6-13 (simulation) and 17-23
(prototype).

Lines of more than PLOT_POINTS samples are drawn through :func:`_plot`, which keeps each
bucket's first, lowest, highest and last sample (in time order): the figure, 880 pixels wide,
looks the same, peaks included, and a 10 s run's figures take less time (20,000 samples a
line at 0.5 ms).
"""

from __future__ import annotations

import contextlib
import gc
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from orchestrator.log.reader import RunData
from orchestrator.report.claims import COMPENSATION_BOUND, COMPENSATION_FROM_S
from orchestrator.report.metrics import (
    AXES,
    aligned,
    compensation_series,
    motor_speed_reference,
    reference_amplitude,
)
from orchestrator.report.png import write_png

if TYPE_CHECKING:
    from matplotlib.axes import Axes

UNITS = ("m", "m", "m", "rad", "rad", "rad")
MARGIN_LEFT_IN, MARGIN_RIGHT_IN, MARGIN_BOTTOM_IN, MARGIN_TOP_IN = 1.1, 0.25, 0.55, 0.4
PLOT_POINTS = 4000
DPI = 110
SOFTWARE = f"wdpr-cosim (matplotlib {matplotlib.__version__})"
BUCKETS = 1000


def _subplots(
    nrows: int = 1, ncols: int = 1, figsize: tuple[float, float] = (8, 4), sharex: bool = False
) -> tuple[Figure, Any]:
    """A figure on the Agg canvas and its axes, as pyplot.subplots gives them, without pyplot:
    nothing here is shown, and closing a pyplot figure runs a garbage collection. The 15
    figures took 1.85 s against 2.11 s through pyplot (2026-12-23, medians of 5 alternating
    passes in one process, the same pixels)."""
    fig = Figure(figsize=figsize)
    FigureCanvasAgg(fig)
    return fig, fig.subplots(nrows, ncols, sharex=sharex)


def _envelope(y: np.ndarray) -> np.ndarray:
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


def _plot(ax: Axes, t: np.ndarray, y: np.ndarray, *args: Any, **kwargs: Any) -> None:
    """ax.plot(t, y, ...) with long lines thinned to their envelope (see the module docstring);
    a 2-D y is one line a column, as ax.plot draws it."""
    if len(t) <= PLOT_POINTS:
        ax.plot(t, y, *args, **kwargs)
        return
    columns = y.reshape(len(t), -1)
    for c in range(columns.shape[1]):
        idx = _envelope(columns[:, c])
        ax.plot(
            t[idx],
            columns[idx, c],
            *args,
            **(kwargs if c == 0 else {k: v for k, v in kwargs.items() if k != "label"}),
        )


def _save(fig: Figure, folder: Path, name: str, written: list[Path]) -> None:
    """The figure as PNG, with margins of fixed inches (room for the tick labels, the axis
    label and the title; ``tight_layout`` would measure every text first: a third of a figure's
    time), written by orchestrator.report.png (rows unfiltered, zlib level 1: a figure's PNG in
    3 ms instead of Pillow's 12, and smaller)."""
    width, height = fig.get_size_inches()
    fig.subplots_adjust(
        left=MARGIN_LEFT_IN / width,
        right=1 - MARGIN_RIGHT_IN / width,
        bottom=MARGIN_BOTTOM_IN / height,
        top=1 - MARGIN_TOP_IN / height,
        hspace=0.3,
    )
    path = folder / name
    fig.set_dpi(DPI)
    fig.canvas.draw()
    write_png(path, np.asarray(fig.canvas.buffer_rgba()), DPI, SOFTWARE)  # type: ignore[attr-defined]
    written.append(path)


def _tracking(
    run: RunData, axes: Sequence[int], title: str, folder: Path, name: str, written: list[Path]
) -> None:
    i_r, i_s, t = aligned(run, "/reference", "/plant/state")
    Xd, X = run.topics["/reference"]["Xd"][i_r], run.topics["/plant/state"]["X"][i_s]
    fig, ax = _subplots(len(axes), 1, figsize=(8, 2.2 * len(axes)), sharex=True)
    for a, k in zip(ax, axes, strict=True):
        _plot(a, t, Xd[:, k], "k--", lw=1, label="desired")
        _plot(a, t, X[:, k], lw=1, label="actual")
        a.set_ylabel(f"{AXES[k]} ({UNITS[k]})")
    ax[0].legend(loc="upper right")
    ax[0].set_title(title)
    ax[-1].set_xlabel("t (s)")
    _save(fig, folder, name, written)


def write_figures(run: RunData, folder: Path) -> list[Path]:
    """Every figure of the run, in paper order, on two processes where forking is safe: Figures
    6-8, 10 and 11 here, and 9, 12-13 and the prototype figures 17-23 in a forked child at the
    same time (orchestrator.report.figure_processes). (A 10 s run's halves took 0.85 and 0.93 s
    in one warm process on 2026-12-23, against 1.02 and 0.80 s with Figure 9 in the first. All in
    one process: 3.1-3.2 s against 1.9-2.1 on two, 2026-12-18.) All here where forking is not
    safe (other threads running, or no fork on this system), and the child's half here if the
    child failed."""
    from orchestrator.report.figure_processes import draw_in_child

    folder.mkdir(parents=True, exist_ok=True)
    child = draw_in_child("second_half", run, folder)
    try:
        written = first_half(run, folder)
    finally:  # the child is waited for, whatever happened here
        drawn = child.written() if child is not None else None
    return sorted(written + (drawn if drawn is not None else second_half(run, folder)))


@contextlib.contextmanager
def _drawing() -> Iterator[None]:
    """What the figures are drawn in: titles at a fixed height (the height matplotlib puts them
    at when no tick label is above the axes, as here; else it measures the axes' tick labels for
    each title: 6 % of the figures' time, the same pixels), and no garbage collection (a figure
    makes thousands of objects, and each collection of the oldest generation walks the whole
    heap: 1.72 s against 1.92 s for the 15 figures, medians of 7 alternating passes, 2026-12-23;
    their cycles, 35 MB at most for all 15, are collected once it ends)."""
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        with matplotlib.rc_context({"axes.titley": 1.0}):
            yield
    finally:
        if was_enabled:
            gc.enable()


# the figures in two halves of about equal time, for two processes
def first_half(run: RunData, folder: Path) -> list[Path]:
    with _drawing():
        return simulation_figures(run, folder)


def second_half(run: RunData, folder: Path) -> list[Path]:
    with _drawing():
        return (
            torque_figure(run, folder)
            + approximation_and_tension_figures(run, folder)
            + prototype_figures(run, folder)
        )


def warm_up() -> None:
    """Draw a small figure and drop it: matplotlib's first draw loads the fonts and the backend
    (a third of a second on this machine), for a process that draws later."""
    fig, ax = _subplots(figsize=(2, 1))
    ax.plot([0.0, 1.0], [0.0, 1.0])
    ax.set_title("t (s)")
    fig.canvas.draw()


def simulation_figures(run: RunData, folder: Path) -> list[Path]:
    """Figures that correspond to the paper's simulation results: 6-8, 10 and 11 (9:
    ``torque_figure``; 12 and 13: ``approximation_and_tension_figures``)."""
    written: list[Path] = []
    if "/reference" in run.topics and "/plant/state" in run.topics:
        _tracking(
            run,
            (0, 1, 2),
            "Position tracking (cf. paper Fig. 6)",
            folder,
            "fig06_position_tracking.png",
            written,
        )
        _tracking(
            run,
            (3, 4, 5),
            "Angle tracking (cf. paper Fig. 7)",
            folder,
            "fig07_angle_tracking.png",
            written,
        )
        i_r, i_s, t = aligned(run, "/reference", "/plant/state")
        Xd = run.topics["/reference"]["Xd"]
        amplitude = reference_amplitude(run)[0]
        e = run.topics["/plant/state"]["X"][i_s] - Xd[i_r]
        fig, ax = _subplots(figsize=(8, 4))
        for k in range(6):
            if amplitude[k] > 1e-9:
                _plot(ax, t, 100 * e[:, k] / amplitude[k], lw=1, label=AXES[k])
        ax.set_ylabel("relative error (% of the axis' amplitude)")
        ax.set_xlabel("t (s)")
        ax.set_title(
            "Relative pose error (cf. paper Fig. 8): error / amplitude of the desired motion"
        )
        ax.legend(ncol=6, fontsize=8)
        _save(fig, folder, "fig08_relative_error_pose.png", written)
    comp = compensation_series(run)
    if comp is not None:
        t_c, z_hat, zeta, amplitude, _ = comp
        fig, ax = _subplots(6, 1, figsize=(8, 11), sharex=True)
        for k in range(6):
            _plot(
                ax[k],
                t_c,
                zeta[:, k],
                "k--",
                lw=1,
                label="zeta (uncertainty, measured over each step)",
            )
            _plot(ax[k], t_c, z_hat[:, k], lw=1, label="z_hat (compensation)")
            ax[k].set_ylabel(AXES[k])
        ax[0].legend(loc="upper right")
        ax[0].set_title("Uncertainty and RBF compensation, eq. (4) units (cf. paper Fig. 10)")
        ax[-1].set_xlabel("t (s)")
        _save(fig, folder, "fig10_uncertainty_vs_compensation.png", written)
        fig, ax = _subplots(figsize=(8, 4))
        _plot(ax, t_c, (z_hat - zeta) / amplitude, lw=0.8)
        for bound in (-COMPENSATION_BOUND, COMPENSATION_BOUND):
            ax.axhline(bound, color="r", ls="--", lw=1)
        ax.axvline(COMPENSATION_FROM_S, color="0.5", ls=":", lw=1)
        ax.set_ylim(-0.2, 0.2)
        ax.legend(AXES, ncol=6, fontsize=8)
        ax.set_ylabel("(z_hat - zeta) / Z")
        ax.set_xlabel("t (s)")
        ax.set_title(
            "Relative compensation error, Z = max |zeta| after the start (cf. paper Fig. 11)"
        )
        _save(fig, folder, "fig11_compensation_relative_error.png", written)
    return written


def torque_figure(run: RunData, folder: Path) -> list[Path]:
    """Figure 9 of the paper's simulation results: the motor torques."""
    written: list[Path] = []
    ctrl = run.topics.get("/controller/output")
    if ctrl is not None:
        fig, ax = _subplots(figsize=(8, 4))
        _plot(ax, ctrl["t"], 1e3 * ctrl["tau"], lw=0.8)
        limit = 1e3 * float(run.parameters("controller").get("torque_limit_N_m", 0.64))
        if limit < 5e3:
            ax.axhline(limit, color="r", ls="--", lw=1)
            ax.axhline(-limit, color="r", ls="--", lw=1, label="torque limit")
            ax.legend()
        ax.set_ylabel("motor torque (N.mm)")
        ax.set_xlabel("t (s)")
        ax.set_title("Motor torques (cf. paper Fig. 9)")
        _save(fig, folder, "fig09_motor_torques.png", written)
    return written


def approximation_and_tension_figures(run: RunData, folder: Path) -> list[Path]:
    """Figures 12 and 13 of the paper's simulation results (drawn beside Figures 6-11)."""
    written: list[Path] = []
    comp = compensation_series(run)
    if comp is not None:
        t_c, z_hat, zeta, _, _ = comp
        fig, ax = _subplots(figsize=(8, 4))
        _plot(ax, t_c, np.linalg.norm(zeta, axis=1), "k--", label="|zeta|")
        _plot(ax, t_c, np.linalg.norm(z_hat, axis=1), label="|z_hat|")
        ax.set_xlabel("t (s)")
        ax.set_title("RBF approximation of |z| (cf. paper Fig. 13)")
        ax.legend()
        _save(fig, folder, "fig13_rbf_approximation.png", written)
    tens = run.topics.get("/plant/tensions")
    if tens is not None:
        fig, ax = _subplots(figsize=(8, 4))
        _plot(ax, tens["t"], tens["T"], lw=0.8)
        ax.axhline(0.0, color="k", lw=0.5)
        ax.set_ylabel("wire tension (N)")
        ax.set_xlabel("t (s)")
        ax.set_title("Wire tensions (cf. paper Fig. 12); below 0: a rigid wire pushes")
        _save(fig, folder, "fig12_wire_tensions.png", written)
    return written


def prototype_figures(run: RunData, folder: Path) -> list[Path]:
    """Figures that correspond to the paper's prototype results, Figures 17-23."""
    written: list[Path] = []
    if not {"/reference", "/plant/state"} <= set(run.topics):
        return written
    i_r, i_s, t = aligned(run, "/reference", "/plant/state")
    X, Xd = run.topics["/plant/state"]["X"][i_s], run.topics["/reference"]["Xd"][i_r]
    amplitude = reference_amplitude(run)[0]
    for name, title, values, unit in (
        ("fig17_actual_pose.png", "Actual pose of the end effector (cf. paper Fig. 17)", X, ""),
        (
            "fig18_absolute_pose_error.png",
            "Absolute pose error (cf. paper Fig. 18)",
            1e3 * (X - Xd),
            " (mm, mrad)",
        ),
    ):
        fig, ax = _subplots(figsize=(8, 4))
        _plot(ax, t, values, lw=0.8)
        ax.legend(AXES, ncol=6, fontsize=8)
        ax.set_xlabel("t (s)")
        ax.set_ylabel("pose" + unit if unit else "pose (m, rad)")
        ax.set_title(title)
        _save(fig, folder, name, written)
    fig, ax = _subplots(figsize=(8, 4))
    for k in range(6):
        if amplitude[k] > 1e-9:
            _plot(ax, t, 100 * (X[:, k] - Xd[:, k]) / amplitude[k], lw=0.8, label=AXES[k])
    ax.legend(fontsize=8)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("relative error (% of amplitude)")
    ax.set_title("Relative pose error (cf. paper Fig. 19)")
    _save(fig, folder, "fig19_relative_pose_error.png", written)
    speeds = motor_speed_reference(run)
    if speeds is not None:
        ts, desired, measured = speeds
        amp = max(float(np.max(np.abs(desired[:, 0]))), 1e-12)
        for name, title, series, ylabel in (
            (
                "fig20_motor1_speed.png",
                "Angular velocity of motor #1 (cf. paper Fig. 20)",
                [(desired[:, 0], "k--", "desired"), (measured[:, 0], "-", "actual")],
                "rad/s",
            ),
            (
                "fig21_motor1_speed_abs_error.png",
                "Absolute error of motor #1 angular velocity (cf. paper Fig. 21)",
                [(measured[:, 0] - desired[:, 0], "-", None)],
                "rad/s",
            ),
            (
                "fig22_motor1_speed_rel_error.png",
                "Relative error of motor #1 angular velocity (cf. paper Fig. 22)",
                [(100 * (measured[:, 0] - desired[:, 0]) / amp, "-", None)],
                "% of its amplitude",
            ),
        ):
            fig, ax = _subplots(figsize=(8, 4))
            for values, style, label in series:
                _plot(ax, ts, values, style, lw=0.8, label=label)
            if series[0][2]:
                ax.legend()
            ax.set_xlabel("t (s)")
            ax.set_ylabel(ylabel)
            ax.set_title(title)
            _save(fig, folder, name, written)
    ctrl = run.topics.get("/controller/output")
    if ctrl is not None:
        fig, ax = _subplots(figsize=(8, 4))
        _plot(ax, ctrl["t"], ctrl["tau"][:, 0], lw=0.8)
        ax.set_xlabel("t (s)")
        ax.set_ylabel("torque (N.m)")
        ax.set_title("Output torque of motor #1 (cf. paper Fig. 23)")
        _save(fig, folder, "fig23_motor1_torque.png", written)
    return written
