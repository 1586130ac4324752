"""A sweep's summary: outcome counts, the share of runs meeting each claim, and the best and
worst runs by the sweep's metric (lower is better: every metric the claims bound is a size)."""

from __future__ import annotations

import math
from collections import Counter

BEST_WORST = 3


def _number(value: object) -> float:
    return (
        float(value)
        if isinstance(value, (int, float)) and not isinstance(value, bool)
        else math.nan
    )


def summary_lines(rows: list[dict], metric: str, swept: list[str]) -> list[str]:
    lines = [
        f"{len(rows)} runs: "
        + ", ".join(
            f"{n} {k}" for k, n in sorted(Counter(r.get("outcome", "?") for r in rows).items())
        )
    ]
    claims = sorted(
        {k[:-4] for r in rows for k in r if k.startswith("claims.") and k.endswith(".met")}
    )
    if claims:
        lines.append("share of runs meeting each claim (a run that stopped meets none):")
        for claim in claims:
            judged = [r for r in rows if (claim + ".met") in r and r[claim + ".met"] is not None]
            met = sum(bool(r[claim + ".met"]) for r in judged)
            lines.append(
                f"  {claim.removeprefix('claims.'):<52} {met:4d} of {len(rows):4d} ({100 * met / len(rows):5.1f} %)"
            )
    ranked = sorted(
        (r for r in rows if math.isfinite(_number(r.get(metric)))), key=lambda r: _number(r[metric])
    )
    if not ranked:
        lines.append(f"no run has a value of {metric!r}")
        return lines

    def describe(r: dict) -> str:
        values = ", ".join(
            f"{k.split('.')[-1]} = {r.get(k)!r:.10}"
            if isinstance(r.get(k), str)
            else f"{k.split('.')[-1]} = {_number(r.get(k)):.4g}"
            for k in swept
        )
        return f"  {r['run_id']:<12} {metric} = {_number(r[metric]):.4g}  ({values}; {r.get('outcome')})"

    lines.append(f"best runs by {metric} (lowest):")
    lines += [describe(r) for r in ranked[:BEST_WORST]]
    lines.append(f"worst runs by {metric} (of the {len(ranked)} that have it):")
    lines += [describe(r) for r in ranked[::-1][:BEST_WORST]]
    return lines
