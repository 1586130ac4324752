"""The ablation table: each controller mode's errors, and the share of the pd / computed_torque
gap that each network mode recovers.

Variants are grouped by what follows the mode in their name (``pd``, ``rbf_pd``, ... alone form
one group; ``pd-moments-0.1``, ``rbf_pd-moments-0.1``, ... another). In a group where both
baselines completed, the share of axis k for mode m is

    (RMS_pd,k - RMS_m,k) / (RMS_pd,k - RMS_computed_torque,k)

1 (100 %): as good as the exact model; above 1: better (the exact model does not know the
disturbance, the network learns it); below 0: worse than pd. Where a baseline stopped early the
gap is not defined, and the table says so. A group with none of these modes (variants that
are not controller modes, as the PMAC scenario's run modes) has no share.
"""

from __future__ import annotations

import math

from orchestrator.report.claims import AXES

BASELINES = ("pd", "computed_torque")
NETWORK_MODES = ("rbf_pd", "rbf_pd_composite")


def _split(variant: str) -> tuple[str, str]:
    mode, _, group = variant.partition("-")
    return mode, group


def _rms(metrics: dict) -> list[float]:
    axes = metrics.get("axes", {})
    return [axes.get(a, {}).get("rms_error", math.nan) for a in AXES]


def _completed(metrics: dict) -> bool:
    return metrics.get("outcome", {}).get("status") == "completed"


def gap_shares(results: dict[str, dict]) -> dict[str, dict]:
    """{group: {"defined": bool, "why": str, "shares": {mode: [share per axis]}}}, for each group
    that holds a baseline or a network mode."""
    groups: dict[str, dict[str, dict]] = {}
    for variant, metrics in results.items():
        mode, group = _split(variant)
        groups.setdefault(group, {})[mode] = metrics
    out = {}
    for group, modes in groups.items():
        if not set(modes) & {*BASELINES, *NETWORK_MODES}:
            continue  # variants that are not controller modes (a PMAC scenario's run modes)
        missing = [b for b in BASELINES if b not in modes]
        stopped = [b for b in BASELINES if b in modes and not _completed(modes[b])]
        if missing or stopped:
            why = (
                f"no {' or '.join(missing)} variant"
                if missing
                else "; ".join(
                    f"{b} stopped at {modes[b].get('duration_s', 0):.3f} s" for b in stopped
                )
            )
            out[group] = {"defined": False, "why": why, "shares": {}}
            continue
        pd, ct = _rms(modes["pd"]), _rms(modes["computed_torque"])
        shares, torque_cost = {}, {}
        pd_peak = modes["pd"].get("torque", {}).get("peak_N_m", math.nan)
        for mode in NETWORK_MODES:
            if mode in modes and _completed(modes[mode]):
                rms = _rms(modes[mode])
                shares[mode] = [
                    (p - r) / (p - c) if abs(p - c) > 0 else math.nan
                    for p, r, c in zip(pd, rms, ct, strict=True)
                ]
                torque_cost[mode] = (
                    modes[mode].get("torque", {}).get("peak_N_m", math.nan) / pd_peak - 1.0
                )
        out[group] = {
            "defined": True,
            "why": "",
            "shares": shares,
            "torque_peak_vs_pd": torque_cost,
        }
    return out


def ablation_lines(results: dict[str, dict]) -> list[str]:
    lines = [
        f"\n{'variant':<30}{'outcome':<11}"
        + "".join(f"{'RMS ' + a:>11}" for a in AXES)
        + f"{'torque peak':>14}"
    ]
    for variant, m in results.items():
        status = m.get("outcome", {}).get("status", "?")
        if not _completed(m):
            status = f"stop {m.get('duration_s', 0):.2f}s"
        lines.append(
            f"{variant:<30}{status:<11}"
            + "".join(f"{r:11.2e}" for r in _rms(m))
            + f"{1e3 * m.get('torque', {}).get('peak_N_m', math.nan):9.1f} N.mm"
        )
    for group, share in gap_shares(results).items():
        label = group or "the default's uncertainty"
        if not share["defined"]:
            lines.append(
                f"share of the pd / computed_torque gap recovered ({label}): not defined: {share['why']}"
            )
            continue
        lines.append(
            f"share of the pd / computed_torque gap recovered ({label}), per axis "
            f"({', '.join(AXES)}), and the torque peak against pd's:"
        )
        for mode, values in share["shares"].items():
            lines.append(
                f"  {mode:<28}"
                + "".join(f"{100 * v:10.0f} %" for v in values)
                + f"   torque {100 * share['torque_peak_vs_pd'][mode]:+.1f} %"
            )
    return lines
