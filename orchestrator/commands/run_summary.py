"""What the run and report commands print of a run: its summary (outcome, errors, torques,
tensions, the paper's claims), the note on a log cut short, and what the report wrote."""

from __future__ import annotations

from pathlib import Path

from orchestrator.report.claims import format_table


def _newtons(value: float) -> str:
    """A tension for the summary: 0.1 N resolution, or 4 digits when a diverged run made it huge."""
    return f"{value:.1f}" if abs(value) < 1e6 else f"{value:.4g}"


def summary_lines(name: str, metrics: dict) -> list[str]:
    """A run's summary from its metrics: the outcome, each axis' errors, the torques, the motors
    (a PMAC run), the tensions, and the paper's claims judged."""
    outcome = metrics.get("outcome", {})
    lines = [
        f"{name}: {outcome.get('status')} after {metrics.get('duration_s', 0):.4f} s"
        + (f" ({outcome['detail']})" if outcome.get("detail") else "")
        + (
            f"; settled at {metrics['settled_at_s']} s"
            if metrics.get("settled_at_s") is not None
            else "; not settled"
        )
    ]
    for axis, m in metrics.get("axes", {}).items():
        rel = m["relative_error_range"]
        rel_text = (
            f"{100 * rel[0]:+7.2f} .. {100 * rel[1]:+7.2f} %" if rel else "        (static axis)"
        )
        lines.append(
            f"  {axis:<6} RMS {m['rms_error']:.3e}  max {m['max_abs_error']:.3e}  relative {rel_text}"
        )
    if "torque" in metrics:
        tq = metrics["torque"]
        lines.append(
            f"  torque peak {1e3 * tq['peak_N_m']:.1f} N.mm (limit {1e3 * tq['limit_N_m']:.0f}), "
            f"saturated {100 * tq['saturated_share']:.1f} % of steps"
        )
    # the PMAC adapter: how it left the motors
    for component, report in metrics.get("components", {}).items():
        if "motors" in report:
            lines.append(f"  {component}: motors {report['motors']}")
    if "tension" in metrics:
        tn = metrics["tension"]
        lines.append(
            f"  tensions {_newtons(tn['min_N'])} .. {_newtons(tn['max_N'])} N, "
            f"{tn['meaning']} {100 * tn['share_of_time_slack_or_negative']:.1f} % of the time"
        )
    claims = metrics.get("claims", {})
    if claims.get("verdicts"):
        title = (
            f"  the paper's {claims['section']} claims: {claims['met']} of {claims['of']} met"
            + ("" if claims.get("completed") else " (the run did not complete: none can be met)")
        )
        lines += format_table(claims["verdicts"], title)
    return lines


def counted(n: int, noun: str) -> str:
    """ "1 figure", "8 figures"."""
    return f"{n} {noun}" + ("" if n == 1 else "s")


def figures_note(written: list[Path], drawn: bool) -> str:
    """What a report wrote besides metrics.json."""
    return counted(len(written), "figure") if drawn else "no figures (--no-figures)"


def cut_short_note(path: Path, complete: bool, duration_s: float | None) -> list[str]:
    """The note of a log that was not closed (its process killed): what it holds, and how to
    make it complete; none for a complete log."""
    if complete:
        return []
    reach = f"t = 0 .. {duration_s:.4f} s" if duration_s is not None else "no step"
    return [
        (
            f"note: {path} was cut short (not closed): read what its completed chunks hold ({reach}); "
            f"`wdpr-cosim recover {path}` rewrites it as a complete log"
        )
    ]
