"""The figures of a run that correspond to the paper's prototype results (section 6):
Figures 17-23, one function each, which draws its figure if the run logged what it needs and
returns its file ([] otherwise)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from orchestrator.log.reader import RunData
from orchestrator.report.figure_drawing import legend_above, over_time, plot, save, subplots
from orchestrator.report.figures_simulation import relative_pose_error
from orchestrator.report.metrics import AXES, logs_tracking, motor_speed_reference, tracked_poses


def _pose_figure(t: np.ndarray, values: np.ndarray, ylabel: str, title: str) -> Figure:
    fig, ax = subplots()
    plot(ax, t, values, lw=0.8)
    over_time(ax, title, ylabel)
    legend_above(ax, AXES, fontsize=8)
    return fig


def fig17(run: RunData, folder: Path) -> list[Path]:
    poses = tracked_poses(run)
    if poses is None:
        return []
    t, X, _ = poses
    title = "Actual pose of the end effector (cf. paper Fig. 17)"
    return save(_pose_figure(t, X, "pose (m, rad)", title), folder, "fig17_actual_pose.png")


def fig18(run: RunData, folder: Path) -> list[Path]:
    poses = tracked_poses(run)
    if poses is None:
        return []
    t, X, Xd = poses
    fig = _pose_figure(
        t, 1e3 * (X - Xd), "pose (mm, mrad)", "Absolute pose error (cf. paper Fig. 18)"
    )
    return save(fig, folder, "fig18_absolute_pose_error.png")


def fig19(run: RunData, folder: Path) -> list[Path]:
    return relative_pose_error(
        run,
        folder,
        "fig19_relative_pose_error.png",
        "Relative pose error (cf. paper Fig. 19)",
        "relative error (% of amplitude)",
        lw=0.8,
    )


def _motor1_figure(
    run: RunData, folder: Path, name: str, title: str, ylabel: str, kind: str
) -> list[Path]:
    """Figures 20-22 from the run's motor speeds against theta'_d = -J(Xd) Xd' / mu: ``kind``
    "speed" (both), "error" (measured - desired) or "relative" (% of the desired's amplitude)."""
    speeds = motor_speed_reference(run)
    if speeds is None or not logs_tracking(run):
        return []
    ts, desired, measured = speeds
    error = measured[:, 0] - desired[:, 0]
    amp = max(float(np.max(np.abs(desired[:, 0]))), 1e-12)
    series: list[tuple[np.ndarray, str, str | None]]
    if kind == "speed":
        series = [(desired[:, 0], "k--", "desired"), (measured[:, 0], "-", "actual")]
    else:
        series = [(error if kind == "error" else 100 * error / amp, "-", None)]
    fig, ax = subplots()
    for values, style, label in series:
        plot(ax, ts, values, style, lw=0.8, label=label)
    over_time(ax, title, ylabel)
    legend_above(ax)  # none for an error alone
    return save(fig, folder, name)


def fig20(run: RunData, folder: Path) -> list[Path]:
    title = "Angular velocity of motor #1 (cf. paper Fig. 20)"
    return _motor1_figure(run, folder, "fig20_motor1_speed.png", title, "rad/s", "speed")


def fig21(run: RunData, folder: Path) -> list[Path]:
    title = "Absolute error of motor #1 angular velocity (cf. paper Fig. 21)"
    return _motor1_figure(run, folder, "fig21_motor1_speed_abs_error.png", title, "rad/s", "error")


def fig22(run: RunData, folder: Path) -> list[Path]:
    title = "Relative error of motor #1 angular velocity (cf. paper Fig. 22)"
    return _motor1_figure(
        run, folder, "fig22_motor1_speed_rel_error.png", title, "% of its amplitude", "relative"
    )


def fig23(run: RunData, folder: Path) -> list[Path]:
    ctrl = run.topics.get("/controller/output")
    if ctrl is None or not logs_tracking(run):
        return []
    fig, ax = subplots()
    plot(ax, ctrl["t"], ctrl["tau"][:, 0], lw=0.8)
    over_time(ax, "Output torque of motor #1 (cf. paper Fig. 23)", "torque (N.m)")
    return save(fig, folder, "fig23_motor1_torque.png")
