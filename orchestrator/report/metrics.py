"""Numbers from a run log: what the paper claims, measured.

Definitions (also written into metrics.json):
- error e = X - Xd at the same instant (the plant's state at t vs the reference sampled at t);
- relative error = e / A, with A the amplitude of that axis' desired motion (from the trajectory
  of the scenario attached to the log; else half the range of Xd over the run); axes that do not
  move have no relative error;
- settled at: the first time after which every axis stays within 5 % of A (moving axes) or
  within 1 mm / 1 mrad (axes that do not move);
- zeta (what the network should learn): the residual of the controller's nominal model along the
  motion that happened, zeta = A0 X'' + B0 X' + C0 - D_g0 - J^T tau (eq. 7, units of eq. 4),
  with X'' the mean acceleration over each step and A0.. built from the controller's own
  parameters; it holds disturbance and model mismatch alike. The controller measures it every
  step and logs it (/controller/rbf zeta: the step that ended at that message's time); logs
  without it get the same quantity computed here from the logged rates;
- compensation relative error = (z_hat - zeta) / Z per axis over each step, z_hat the
  compensation applied over the step, Z = max |zeta| of that axis from 1 s on (the start
  transient excluded; from half the run for runs under 2 s);
- claims: see orchestrator/report/claims.py (each claim's bound, measured value, verdict, and the time
  from which it holds).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np

from orchestrator.log.reader import RunData
from orchestrator.report import claims as cl

# wdpr's modules are imported where they are used: the figure processes import this module for
# its series, which travel with the run, and so never load the physical parameters (wdpr.params
# and its TOML parser: 15 ms of their start, before their first figure)

if TYPE_CHECKING:
    from wdpr.model import PlantModel

SETTLE_SHARE = 0.05
STATIC_TOLERANCE = np.array([1e-3, 1e-3, 1e-3, 1e-3, 1e-3, 1e-3])  # m and rad
AXES = ("x", "y", "z", "roll", "pitch", "yaw")
Series = TypeVar("Series")


def derived_once(compute: Callable[[RunData], Series]) -> Callable[[RunData], Series]:
    """``compute(run)`` once per run, kept in ``run.derived``: the metrics and the figures both
    use these series, and a figure process that gets the run with them (figure_processes) draws
    without numba's kernels."""
    name = compute.__name__

    @functools.wraps(compute)
    def once(run: RunData) -> Series:
        if name not in run.derived:
            run.derived[name] = compute(run)
        return run.derived[name]

    return once


def aligned(run: RunData, a: str, b: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Row indices of topics a and b at common times (to the nanosecond), and those times."""
    ta = np.round(run.topics[a]["t"] * 1e9).astype(np.int64)
    tb = np.round(run.topics[b]["t"] * 1e9).astype(np.int64)
    common, ia, ib = np.intersect1d(ta, tb, return_indices=True)
    return ia, ib, common * 1e-9


def logs_tracking(run: RunData) -> bool:
    """Whether the run logged both the desired pose and the plant's (what the tracking figures
    and claims need)."""
    return "/reference" in run.topics and "/plant/state" in run.topics


@derived_once
def tracked_poses(run: RunData) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """(t, X, Xd): the plant's pose and the desired one at the times both were logged, or None
    if the run logged either not at all."""
    if not logs_tracking(run):
        return None
    i_r, i_s, t = aligned(run, "/reference", "/plant/state")
    return t, run.topics["/plant/state"]["X"][i_s], run.topics["/reference"]["Xd"][i_r]


def controller_model(run: RunData) -> tuple[PlantModel, bool]:
    """The controller's nominal PlantModel and its compensate_gravity flag, from the logged parameters."""
    from controller_fmu.variables import NOMINAL_PARAMETERS, PARAMETERS
    from wdpr.geometry import load_geometry
    from wdpr.model import build_model
    from wdpr.params import load_physical_params, with_overrides

    logged = run.parameters("controller")
    starts = {v.name: v.start for v in PARAMETERS}

    def value(n: str) -> Any:
        return logged.get(n, starts[n])

    params = with_overrides(
        load_physical_params(),
        {key: float(value(name)) for name, key in NOMINAL_PARAMETERS.items()},
    )
    return build_model(load_geometry(value("geometry")), params), bool(value("compensate_gravity"))


def zeta_of_run(run: RunData) -> tuple[np.ndarray, np.ndarray] | None:
    """(t, zeta (n, 6)): the nominal model's residual along the logged motion (see the definitions)."""
    if not {"/plant/state", "/controller/output"} <= set(run.topics):
        return None
    from wdpr.kinematics import pose_jacobian
    from wdpr.nominal import nominal_model

    model, compensate_gravity = controller_model(run)
    state, ctrl = run.topics["/plant/state"], run.topics["/controller/output"]
    i_c, i_s, t = aligned(run, "/controller/output", "/plant/state")
    keep = i_s + 1 < len(state["t"])
    i_c, i_s, t = i_c[keep], i_s[keep], t[keep]
    h = state["t"][i_s + 1] - state["t"][i_s]
    accel = (state["dX"][i_s + 1] - state["dX"][i_s]) / h[:, None]
    zeta = np.empty((len(t), 6))
    for k, (X, dX, a, tau) in enumerate(
        zip(state["X"][i_s], state["dX"][i_s], accel, ctrl["tau"][i_c], strict=True)
    ):
        A, B, C, D_g = nominal_model(X, dX, model)
        J = pose_jacobian(model.frame_points_m, model.platform_points_m, X)
        zeta[k] = A @ a + B @ dX + C - (D_g if compensate_gravity else 0.0) - J.T @ tau
    return t, zeta


@derived_once
def compensation_series(
    run: RunData,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, str] | None:
    """(t, z_hat, zeta, Z, source): per step from t, the compensation applied and the uncertainty
    measured over it, the normaliser Z (6,) of the compensation relative error (see the
    definitions), and where zeta came from."""
    rbf = run.topics.get("/controller/rbf")
    if rbf is None or "z_hat" not in rbf:
        return None
    step_s = float(run.metadata.get("run", {}).get("step_s", "nan"))
    consecutive = (
        np.isclose(np.diff(rbf["t"]), step_s, rtol=1e-6, atol=1e-12)
        if len(rbf["t"]) > 1
        else np.zeros(0, bool)
    )
    # row k + 1's zeta is of the step that z_hat of row k was applied over
    if "zeta" in rbf and consecutive.any():
        t, z_hat, zeta = (
            rbf["t"][:-1][consecutive],
            rbf["z_hat"][:-1][consecutive],
            rbf["zeta"][1:][consecutive],
        )
        source = "logged by the controller"
    else:  # no zeta logged, or not every step (log_every > 1): the same quantity from the logged rates
        if not np.all(np.isfinite(run.topics.get("/plant/state", {}).get("X", np.zeros(1)))):
            return None
        offline = zeta_of_run(run)
        if offline is None:
            return None
        t_z, z = offline
        _, iz, ir = np.intersect1d(
            np.round(t_z * 1e9).astype(np.int64),
            np.round(rbf["t"] * 1e9).astype(np.int64),
            return_indices=True,
        )
        t, z_hat, zeta = t_z[iz], rbf["z_hat"][ir], z[iz]
        source = "computed from the logged rates"
    keep = np.all(np.isfinite(zeta), axis=1) & np.all(np.isfinite(z_hat), axis=1)
    t, z_hat, zeta = t[keep], z_hat[keep], zeta[keep]
    if not len(t):
        return None
    from_s = cl.ZETA_AMPLITUDE_FROM_S if t[-1] >= 2 * cl.ZETA_AMPLITUDE_FROM_S else 0.5 * t[-1]
    late = t >= from_s
    amplitude = np.maximum(np.max(np.abs(zeta[late] if late.any() else zeta), axis=0), 1e-300)
    return t, z_hat, zeta, amplitude, source


@derived_once
def trajectory_spec(run: RunData) -> dict | None:
    """The trajectory component's table of the scenario attached to the log, or the parameters
    of a trajectory FMU named ``trajectory``; None if neither. Once per run: the amplitudes, the
    claims' section and each figure process's choice of figures all ask (each attachment
    parsed as TOML)."""
    import tomllib

    for text in run.attachments.values():
        try:
            scenario = tomllib.loads(text.decode())
        except (UnicodeDecodeError, tomllib.TOMLDecodeError):
            continue
        for spec in scenario.get("components", {}).values():
            if spec.get("type") == "trajectory":
                return spec
    # the trajectory as an FMU (WDPRTrajectory, as in an SSP package): its parameters
    from wdpr.trajectories import TRAJECTORIES, amplitudes_taken

    parameters = run.parameters("trajectory")
    name = parameters.get("trajectory")
    if isinstance(name, str):
        amplitudes = amplitudes_taken(name, parameters) if name in TRAJECTORIES else {}
        return {"trajectory": name, "amplitudes": amplitudes}
    return None


# the paper's section whose claims (and figures) a run of each trajectory is judged by
SECTIONS = {"paper-6dof": "simulation", "prototype-1dof": "prototype"}


def trajectory_name(run: RunData) -> str | None:
    spec = trajectory_spec(run)
    return None if spec is None else str(spec.get("trajectory", "paper-6dof"))


def paper_section(run: RunData) -> str | None:
    """The paper's section that judges the run: "simulation" (section 5) for a run of eq. (36),
    "prototype" (section 6) for a run of the prototype's trajectory, None for any other run."""
    return SECTIONS.get(trajectory_name(run) or "")


@derived_once
def reference_amplitude(run: RunData) -> tuple[np.ndarray, np.ndarray]:
    """Per-axis amplitude of the desired pose and of its rate."""
    from wdpr.trajectories import trajectory_by_name

    spec = trajectory_spec(run)
    if spec is not None:
        traj = trajectory_by_name(
            spec.get("trajectory", "paper-6dof"), **spec.get("amplitudes", {})
        )
        return np.abs(traj.amplitude), np.abs(traj.amplitude * traj.omega_rad_per_s)
    Xd, dXd = run.topics["/reference"]["Xd"], run.topics["/reference"]["dXd"]
    return 0.5 * (Xd.max(axis=0) - Xd.min(axis=0)), 0.5 * (dXd.max(axis=0) - dXd.min(axis=0))


@derived_once
def motor_speed_reference(run: RunData) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """(t, desired, measured) speeds of every motor: theta'_d = -J(Xd) Xd' / mu (rigid wires)."""
    if not {"/reference", "/plant/motors"} <= set(run.topics):
        return None
    from wdpr.kinematics_batch import wire_length_rates

    model, _ = controller_model(run)
    i_r, i_m, t = aligned(run, "/reference", "/plant/motors")
    ref = run.topics["/reference"]
    rates = wire_length_rates(
        model.frame_points_m,
        model.platform_points_m,
        np.ascontiguousarray(ref["Xd"][i_r]),
        np.ascontiguousarray(ref["dXd"][i_r]),
    )
    desired = -rates / model.mu_m_per_rad
    return t, desired, run.topics["/plant/motors"]["dtheta"][i_m]


def _range(a: np.ndarray) -> list[float] | None:
    return [float(np.min(a)), float(np.max(a))] if a.size else None


def compute_metrics(run: RunData) -> dict:
    outcome = run.metadata.get("outcome", {"status": "unknown (log cut short)", "detail": ""})
    out: dict = {
        "definitions": __doc__.split("Definitions (also written into metrics.json):")[1].strip(),
        "log_complete": run.complete,
        "log_reaches_s": run.reaches_s(),
        "outcome": outcome,
        "components": {
            k.removeprefix("component."): v
            for k, v in run.metadata.items()
            if k.startswith("component.")
        },
    }
    ref, state = run.topics.get("/reference"), run.topics.get("/plant/state")
    tracking = None  # (t, e, e', amplitude, rate amplitude), for the claims too
    if ref is not None and state is not None:
        i_r, i_s, t = aligned(run, "/reference", "/plant/state")
    if ref is not None and state is not None and len(t):
        e = state["X"][i_s] - ref["Xd"][i_r]
        de = state["dX"][i_s] - ref["dXd"][i_r]
        amplitude, rate_amplitude = reference_amplitude(run)
        tracking = (t, e, de, amplitude, rate_amplitude)
        out["duration_s"] = float(t[-1]) if t.size else 0.0
        axes = {}
        for k, axis in enumerate(AXES):
            moving = amplitude[k] > 1e-9
            axes[axis] = {
                "rms_error": float(np.sqrt(np.mean(e[:, k] ** 2))),
                "max_abs_error": float(np.max(np.abs(e[:, k]))),
                "amplitude": float(amplitude[k]),
                "relative_error_range": _range(e[:, k] / amplitude[k]) if moving else None,
                "rate_relative_error_range": _range(de[:, k] / rate_amplitude[k])
                if rate_amplitude[k] > 1e-9
                else None,
            }
        out["axes"] = axes
        tolerance = np.where(amplitude > 1e-9, SETTLE_SHARE * amplitude, STATIC_TOLERANCE)
        outside = np.any(np.abs(e) > tolerance, axis=1)
        out["settled_at_s"] = (
            float(t[0])
            if not outside.any()
            else float(t[np.flatnonzero(outside)[-1] + 1])
            if np.flatnonzero(outside)[-1] + 1 < len(t)
            else None
        )
        out["stopped_early"] = outcome.get("status") != "completed"
    ctrl = run.topics.get("/controller/output")
    if ctrl is not None and len(ctrl["t"]):
        from wdpr.params import load_physical_params

        limit = float(
            run.parameters("controller").get(
                "torque_limit_N_m", load_physical_params().drive.torque_limit_N_m
            )
        )
        peak = float(np.max(np.abs(ctrl["tau"])))
        out["torque"] = {
            "peak_N_m": peak,
            "limit_N_m": limit,
            "peak_over_limit": peak / limit,
            "saturated_share": float(np.mean(ctrl["saturated"] > 0)),
            "infeasible_tension_share": float(np.mean(ctrl["tensions_feasible"] < 0.5)),
        }
    tens = run.topics.get("/plant/tensions")
    if tens is not None and len(tens["t"]):
        wire_model = run.parameters("plant").get("wire_model", "elastic")
        out["tension"] = {
            "min_N": float(np.min(tens["T"])),
            "max_N": float(np.max(tens["T"])),
            "share_of_time_slack_or_negative": float(np.mean(tens["n_slack"] > 0)),
            "meaning": "negative (rigid wires push)"
            if wire_model == "rigid"
            else "slack (elastic wires)",
        }
    speeds = motor_speed_reference(run)
    if speeds is not None and len(speeds[0]):
        ts, desired, measured = speeds
        err = measured[:, 0] - desired[:, 0]
        amp = float(np.max(np.abs(desired[:, 0])))
        late = ts > 1.0  # the drives start at rest while the desired motion starts moving
        out["motor1_speed"] = {
            "abs_error_range_rad_per_s": _range(err),
            "relative_error_range": _range(err / amp) if amp > 1e-9 else None,
            "after_1s_abs_error_range_rad_per_s": _range(err[late]),
            "after_1s_relative_error_range": _range(err[late] / amp) if amp > 1e-9 else None,
            "desired_amplitude_rad_per_s": amp,
        }
    comp = compensation_series(run)
    if comp is not None:
        t_c, z_hat, zeta, amplitude, source = comp
        rel = (z_hat - zeta) / amplitude
        late = t_c >= cl.COMPENSATION_FROM_S
        out["compensation"] = {
            "after_s": cl.COMPENSATION_FROM_S,
            "relative_error_range_per_axis": {a: _range(rel[late, k]) for k, a in enumerate(AXES)},
            "zeta_amplitude_per_axis": dict(zip(AXES, amplitude.tolist(), strict=True)),
            "normalised_by": "max |zeta| of that axis from 1 s on (half the run if under 2 s)",
            "zeta_source": source,
        }
    out["claims"] = judge_claims(run, out, comp, tracking, speeds)
    return out


def judge_claims(run: RunData, metrics: dict, comp: Any, tracking: Any, speeds: Any) -> dict:
    """The verdicts of the claims that apply to this run (orchestrator.report.claims), from what
    compute_metrics has already computed: the compensation series, the tracking errors
    (t, e, e', amplitudes) and the motor speeds."""
    completed = metrics.get("outcome", {}).get("status") == "completed"
    trajectory = trajectory_name(run)
    section = paper_section(run)
    verdicts: list[cl.Verdict] = []
    ctrl = run.topics.get("/controller/output")
    if section is None or tracking is None:
        return {
            "section": section,
            "trajectory": trajectory,
            "verdicts": [],
            "definitions": cl.__doc__.split("Definitions (also in metrics.json):")[1].strip(),
        }
    t, e, de, amplitude, rate_amplitude = tracking
    if section == "simulation":
        verdicts += cl.pose_verdicts(t, e, de, amplitude, rate_amplitude, completed)
        mode = run.parameters("controller").get("mode", "rbf_pd")
        if comp is not None and mode in cl.LEARNING_MODES:
            t_c, z_hat, zeta, Z, _ = comp
            verdicts.append(cl.compensation_verdict(t_c, (z_hat - zeta) / Z, completed))
        if ctrl is not None and len(ctrl["t"]):
            verdicts += cl.torque_verdicts(ctrl["t"], ctrl["tau"], completed)
        tens = run.topics.get("/plant/tensions")
        if tens is not None and len(tens["t"]):
            verdicts.append(
                cl.tension_verdict(
                    tens["t"],
                    tens["T"],
                    tens["n_slack"],
                    metrics.get("tension", {}).get("meaning", ""),
                    completed,
                )
            )
    else:
        verdicts += cl.prototype_verdicts(t, e, amplitude, completed)
        if speeds is not None and len(speeds[0]):
            ts, desired, measured = speeds
            verdicts += cl.motor_speed_verdicts(
                ts, measured[:, 0] - desired[:, 0], float(np.max(np.abs(desired[:, 0]))), completed
            )
        if ctrl is not None and len(ctrl["t"]):
            verdicts.append(cl.prototype_torque_verdict(ctrl["t"], ctrl["tau"], completed))
    return {
        "section": section,
        "trajectory": trajectory,
        "completed": completed,
        "met": sum(v.met for v in verdicts),
        "of": len(verdicts),
        "verdicts": [v.as_dict() for v in verdicts],
        "definitions": cl.__doc__.split("Definitions (also in metrics.json):")[1].strip(),
    }
