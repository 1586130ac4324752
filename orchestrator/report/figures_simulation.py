"""The figures of a run that correspond to the paper's simulation results (section 5):
Figures 6-13, one function each, which draws its figure if the run logged what it needs and
returns its file ([] otherwise)."""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from orchestrator.log.reader import RunData
from orchestrator.report.claims import COMPENSATION_BOUND, COMPENSATION_FROM_S
from orchestrator.report.figure_drawing import (
    UNITS,
    legend_above,
    over_time,
    plot,
    save,
    subplots,
)
from orchestrator.report.metrics import (
    AXES,
    compensation_series,
    reference_amplitude,
    tracked_poses,
)

Draw = Callable[[RunData, Path], list[Path]]


def _tracking(run: RunData, axes: Sequence[int], title: str, folder: Path, name: str) -> list[Path]:
    poses = tracked_poses(run)
    if poses is None:
        return []
    t, X, Xd = poses
    fig, ax = subplots(len(axes), 1, figsize=(8, 2.2 * len(axes)), sharex=True)
    for a, k in zip(ax, axes, strict=True):
        plot(a, t, Xd[:, k], "k--", lw=1, label="desired")
        plot(a, t, X[:, k], lw=1, label="actual")
        a.set_ylabel(f"{AXES[k]} ({UNITS[k]})")
    ax[0].set_title(title)
    legend_above(ax[0])
    ax[-1].set_xlabel("t (s)")
    return save(fig, folder, name)


Compensation = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, str]


def _of_compensation(draw: Callable[[Compensation, Path], list[Path]]) -> Draw:
    """A figure of the run's compensation series (t, z_hat, zeta, Z, source; see
    orchestrator.report.metrics.compensation_series), drawn if the run has them."""

    @functools.wraps(draw)
    def figure(run: RunData, folder: Path) -> list[Path]:
        comp = compensation_series(run)
        return [] if comp is None else draw(comp, folder)

    return figure


def fig06(run: RunData, folder: Path) -> list[Path]:
    return _tracking(
        run,
        (0, 1, 2),
        "Position tracking (cf. paper Fig. 6)",
        folder,
        "fig06_position_tracking.png",
    )


def fig07(run: RunData, folder: Path) -> list[Path]:
    return _tracking(
        run, (3, 4, 5), "Angle tracking (cf. paper Fig. 7)", folder, "fig07_angle_tracking.png"
    )


def relative_pose_error(
    run: RunData, folder: Path, name: str, title: str, ylabel: str, lw: float
) -> list[Path]:
    """Each moving axis' pose error in % of the amplitude of its desired motion: Figure 8 here,
    Figure 19 in orchestrator.report.figures_prototype."""
    poses = tracked_poses(run)
    if poses is None:
        return []
    t, X, Xd = poses
    amplitude = reference_amplitude(run)[0]
    e = X - Xd
    fig, ax = subplots()
    for k in range(6):
        if amplitude[k] > 1e-9:
            plot(ax, t, 100 * e[:, k] / amplitude[k], lw=lw, label=AXES[k])
    over_time(ax, title, ylabel)
    legend_above(ax, fontsize=8)
    return save(fig, folder, name)


def fig08(run: RunData, folder: Path) -> list[Path]:
    return relative_pose_error(
        run,
        folder,
        "fig08_relative_error_pose.png",
        "Relative pose error (cf. paper Fig. 8): error / amplitude of the desired motion",
        "relative error (% of the axis' amplitude)",
        lw=1,
    )


def fig09(run: RunData, folder: Path) -> list[Path]:
    ctrl = run.topics.get("/controller/output")
    if ctrl is None:
        return []
    fig, ax = subplots()
    plot(ax, ctrl["t"], 1e3 * ctrl["tau"], lw=0.8)
    limit = 1e3 * float(run.parameters("controller").get("torque_limit_N_m", 0.64))
    if limit < 5e3:
        ax.axhline(limit, color="r", ls="--", lw=1)
        ax.axhline(-limit, color="r", ls="--", lw=1, label="torque limit")
    over_time(ax, "Motor torques (cf. paper Fig. 9)", "motor torque (N.mm)")
    legend_above(ax)  # none without the limit's lines
    return save(fig, folder, "fig09_motor_torques.png")


@_of_compensation
def fig10(comp: Compensation, folder: Path) -> list[Path]:
    t_c, z_hat, zeta, _, _ = comp
    fig, ax = subplots(6, 1, figsize=(8, 11), sharex=True)
    for k in range(6):
        plot(
            ax[k], t_c, zeta[:, k], "k--", lw=1, label="zeta (uncertainty, measured over each step)"
        )
        plot(ax[k], t_c, z_hat[:, k], lw=1, label="z_hat (compensation)")
        ax[k].set_ylabel(AXES[k])
    ax[0].set_title("Uncertainty and RBF compensation, eq. (4) units (cf. paper Fig. 10)")
    legend_above(ax[0])
    ax[-1].set_xlabel("t (s)")
    return save(fig, folder, "fig10_uncertainty_vs_compensation.png")


@_of_compensation
def fig11(comp: Compensation, folder: Path) -> list[Path]:
    t_c, z_hat, zeta, amplitude, _ = comp
    fig, ax = subplots()
    plot(ax, t_c, (z_hat - zeta) / amplitude, lw=0.8)
    for bound in (-COMPENSATION_BOUND, COMPENSATION_BOUND):
        ax.axhline(bound, color="r", ls="--", lw=1)
    ax.axvline(COMPENSATION_FROM_S, color="0.5", ls=":", lw=1)
    ax.set_ylim(-0.2, 0.2)
    over_time(
        ax,
        "Relative compensation error, Z = max |zeta| after the start (cf. paper Fig. 11)",
        "(z_hat - zeta) / Z",
    )
    legend_above(ax, AXES, fontsize=8)
    return save(fig, folder, "fig11_compensation_relative_error.png")


def fig12(run: RunData, folder: Path) -> list[Path]:
    tens = run.topics.get("/plant/tensions")
    if tens is None:
        return []
    fig, ax = subplots()
    plot(ax, tens["t"], tens["T"], lw=0.8)
    ax.axhline(0.0, color="k", lw=0.5)
    over_time(
        ax, "Wire tensions (cf. paper Fig. 12); below 0: a rigid wire pushes", "wire tension (N)"
    )
    return save(fig, folder, "fig12_wire_tensions.png")


@_of_compensation
def fig13(comp: Compensation, folder: Path) -> list[Path]:
    t_c, z_hat, zeta, _, _ = comp
    fig, ax = subplots()
    plot(ax, t_c, np.linalg.norm(zeta, axis=1), "k--", label="|zeta|")
    plot(ax, t_c, np.linalg.norm(z_hat, axis=1), label="|z_hat|")
    over_time(ax, "RBF approximation of |z| (cf. paper Fig. 13)", "|z| (units of eq. 4)")
    legend_above(ax)
    return save(fig, folder, "fig13_rbf_approximation.png")
