"""The paper's claims (../shared/paper/ERRATA.md, "Claims to reproduce"), judged on a run's log.

Each claim is a bound on a time series measured from the log. A verdict holds four numbers: the
paper's bound, the measured value (the largest |value| from the time the paper states, or from
the start), met or not, and the time from which the series stays within the bound to the end of
the run ("holds from"; None if it never does). A run that stopped early meets nothing: its
verdicts say "not met" with what was measured before the stop.

Which claims apply: the simulation claims (section 5) to a run of the 6-DOF trajectory of
eq. (36), the prototype claims (section 6) to a run of the 1-DOF prototype trajectory; the
compensation claim only to a controller whose network learns (mode rbf_pd or rbf_pd_composite).

Definitions (also in metrics.json):
- pose relative error: (X - Xd) / A per moving axis, A the amplitude of that axis' desired motion;
  pose-rate relative error: (X' - Xd') / (A omega);
- compensation relative error: (z_hat - zeta) / Z per axis, z_hat the compensation applied over
  a step and zeta the uncertainty measured over the same step (logged by the controller, see
  docs/log-format.md), Z = max |zeta| of that axis from ZETA_AMPLITUDE_FROM_S (the start
  transient excluded; half the run for runs shorter than twice that);
- torque settling: the last time any motor's |tau| exceeds 1.2 times its largest |tau| over the
  second half of the run (the start's peaks are over from then on);
- tensions "change little": no wire slack (elastic) or pushing (rigid, negative tension).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

POSE_BOUND = 0.05  # +/- 5 %
COMPENSATION_BOUND = 0.025
COMPENSATION_FROM_S = 0.02  # "tend to be consistent after 0.02 s"
ZETA_AMPLITUDE_FROM_S = 1.0
TORQUE_BOUND_N_M = 0.640  # "does not exceed the rated torque of the motor (640 N.mm)"
TORQUE_SETTLING_PAPER_S = 2.8
TORQUE_SETTLING_SHARE = 1.2
PROTOTYPE_ERROR_BOUND_M = 3e-3
PROTOTYPE_RELATIVE_BOUND = 0.01
MOTOR1_SPEED_BOUND_RAD_PER_S = 0.1
MOTOR1_SPEED_RELATIVE_BOUND = 0.015
PROTOTYPE_TORQUE_BOUND_N_M = 0.08
LEARNING_MODES = ("rbf_pd", "rbf_pd_composite")
AXES = ("x", "y", "z", "roll", "pitch", "yaw")


@dataclass
class Verdict:
    claim: str
    bound: str
    measured: float | None  # in the unit of ``unit``
    unit: str
    met: bool
    holds_from_s: float | None
    detail: str = ""
    bound_value: float | None = None  # the bound in the unit of ``measured`` (for plots and tables)

    def as_dict(self) -> dict:
        return asdict(self)


def holds_from(t: np.ndarray, within: np.ndarray) -> float | None:
    """The first time from which ``within`` is true to the end; None if it is false at the end."""
    if not within.size or not within[-1]:
        return None
    outside = np.flatnonzero(~within)
    return float(t[0]) if not outside.size else float(t[outside[-1] + 1])


def bound_verdict(
    claim: str,
    bound_text: str,
    t: np.ndarray,
    size: np.ndarray,
    bound: float,
    unit: str,
    from_s: float = 0.0,
    scale: float = 1.0,
    completed: bool = True,
    detail: str = "",
) -> Verdict:
    """A claim that ``size`` (>= 0, per sample) stays within ``bound`` from ``from_s`` on."""
    late = t >= from_s
    if not late.any():
        return Verdict(
            claim,
            bound_text,
            None,
            unit,
            False,
            None,
            "no samples after the claim's start" + detail,
            bound * scale,
        )
    finite = np.isfinite(size)
    peak = float(np.max(np.where(finite, size, np.inf)[late]))
    met = bool(completed and peak <= bound)
    return Verdict(
        claim,
        bound_text,
        peak * scale,
        unit,
        met,
        holds_from(t, finite & (size <= bound)),
        detail,
        bound * scale,
    )


def pose_verdicts(
    t: np.ndarray,
    e: np.ndarray,
    de: np.ndarray,
    amplitude: np.ndarray,
    rate_amplitude: np.ndarray,
    completed: bool,
) -> list[Verdict]:
    moving = amplitude > 1e-9
    rel = np.abs(e[:, moving] / amplitude[moving]).max(axis=1) if moving.any() else np.zeros(len(t))
    rate_moving = rate_amplitude > 1e-9
    rel_rate = (
        np.abs(de[:, rate_moving] / rate_amplitude[rate_moving]).max(axis=1)
        if rate_moving.any()
        else np.zeros(len(t))
    )
    return [
        bound_verdict(
            "pose relative error",
            "+/-5 %",
            t,
            rel,
            POSE_BOUND,
            "%",
            scale=100.0,
            completed=completed,
        ),
        bound_verdict(
            "pose-rate relative error",
            "+/-5 %",
            t,
            rel_rate,
            POSE_BOUND,
            "%",
            scale=100.0,
            completed=completed,
        ),
    ]


def compensation_verdict(t: np.ndarray, rel: np.ndarray, completed: bool) -> Verdict:
    """``rel`` (n, 6): the compensation relative error per axis."""
    entries = [holds_from(t, np.abs(rel[:, k]) <= COMPENSATION_BOUND) for k in range(rel.shape[1])]
    entry_text = ", ".join(
        f"{a} {'never' if s is None else f'{s:.3f}'}" for a, s in zip(AXES, entries, strict=True)
    )
    return bound_verdict(
        f"compensation relative error after {COMPENSATION_FROM_S} s",
        "+/-0.025",
        t,
        np.abs(rel).max(axis=1),
        COMPENSATION_BOUND,
        "",
        from_s=COMPENSATION_FROM_S,
        completed=completed,
        detail=f"each axis within the band from (s): {entry_text}",
    )


def torque_verdicts(t: np.ndarray, tau: np.ndarray, completed: bool) -> list[Verdict]:
    size = np.abs(tau).max(axis=1)
    out = [
        bound_verdict(
            "motor torques below the rated torque",
            "640 N.mm",
            t,
            size,
            TORQUE_BOUND_N_M,
            "N.mm",
            scale=1e3,
            completed=completed,
        )
    ]
    second_half = t >= 0.5 * t[-1] if len(t) else np.zeros(0, dtype=bool)
    if second_half.any():
        steady = np.abs(tau[second_half]).max(axis=0)
        beyond = np.any(np.abs(tau) > TORQUE_SETTLING_SHARE * steady, axis=1)
        settled = holds_from(t, ~beyond)
        out.append(
            Verdict(
                "motor torques settle",
                f"after about {TORQUE_SETTLING_PAPER_S} s",
                settled,
                "s",
                bool(completed and settled is not None and settled <= TORQUE_SETTLING_PAPER_S),
                settled,
                f"the last time a motor's |tau| exceeds {TORQUE_SETTLING_SHARE} x its largest over the "
                "second half of the run",
                TORQUE_SETTLING_PAPER_S,
            )
        )
    return out


def tension_verdict(
    t: np.ndarray, T: np.ndarray, n_slack: np.ndarray, meaning: str, completed: bool
) -> Verdict:
    share = float(np.mean(n_slack > 0)) if len(t) else 0.0
    minimum = float(np.min(T)) if T.size else float("nan")
    return Verdict(
        "wire tensions stay positive (change little)",
        "no slack or negative tension",
        minimum,
        "N (min)",
        bool(completed and share == 0.0),
        holds_from(t, n_slack <= 0),
        f"{meaning} {100 * share:.1f} % of the time",
        0.0,
    )


def prototype_verdicts(
    t: np.ndarray, e: np.ndarray, amplitude: np.ndarray, completed: bool
) -> list[Verdict]:
    x = np.abs(e[:, :3]).max(axis=1)
    moving = amplitude[:3] > 1e-9
    rel = np.abs(e[:, :3][:, moving] / amplitude[:3][moving]).max(axis=1)
    return [
        bound_verdict(
            "absolute pose error",
            "+/-3 mm",
            t,
            x,
            PROTOTYPE_ERROR_BOUND_M,
            "mm",
            scale=1e3,
            completed=completed,
        ),
        bound_verdict(
            "relative pose error",
            "+/-1 %",
            t,
            rel,
            PROTOTYPE_RELATIVE_BOUND,
            "%",
            scale=100.0,
            completed=completed,
        ),
    ]


def motor_speed_verdicts(
    t: np.ndarray, err: np.ndarray, amplitude: float, completed: bool
) -> list[Verdict]:
    out = [
        bound_verdict(
            "motor #1 speed error",
            "+/-0.1 rad/s",
            t,
            np.abs(err),
            MOTOR1_SPEED_BOUND_RAD_PER_S,
            "rad/s",
            completed=completed,
        )
    ]
    if amplitude > 1e-9:
        out.append(
            bound_verdict(
                "motor #1 speed relative error",
                "+/-1.5 %",
                t,
                np.abs(err) / amplitude,
                MOTOR1_SPEED_RELATIVE_BOUND,
                "%",
                scale=100.0,
                completed=completed,
            )
        )
    return out


def prototype_torque_verdict(t: np.ndarray, tau: np.ndarray, completed: bool) -> Verdict:
    return bound_verdict(
        "motor #1 torque",
        "+/-0.08 N.m",
        t,
        np.abs(tau[:, 0]),
        PROTOTYPE_TORQUE_BOUND_N_M,
        "N.m",
        completed=completed,
    )


def format_table(verdicts: list[dict], title: str) -> list[str]:
    """The claims as lines of a table (what ``run`` and ``report`` print)."""
    lines = [title, f"  {'claim':<44} {'paper':<30} {'measured':>14}  {'verdict':<8} holds from"]
    for v in verdicts:
        m = v["measured"]
        measured = "-" if m is None else f"{m:.4g} {v['unit']}".strip()
        since = "never" if v["holds_from_s"] is None else f"{v['holds_from_s']:.3f} s"
        lines.append(
            f"  {v['claim']:<44} {v['bound']:<30} {measured:>14}  {'met' if v['met'] else 'NOT MET':<8} {since}"
        )
        if v.get("detail"):
            lines.append(f"  {'':<44} {v['detail']}")
    return lines
