"""Range checks for parameter files: every problem is collected, then reported together."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Range:
    """An allowed interval for one scalar parameter, with its unit for messages."""

    low: float
    high: float
    unit: str
    low_open: bool = False
    high_open: bool = False
    integer: bool = False

    def describe(self) -> str:
        left = "(" if self.low_open else "["
        right = ")" if self.high_open else "]"
        kind = "integer " if self.integer else ""
        return f"{kind}{left}{self.low:g}, {self.high:g}{right} {self.unit}".rstrip()

    def problem(self, where: str, value: Any) -> str | None:
        """The message for ``value`` if it is not allowed, else None."""
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return f"{where} = {value!r} is not a number; allowed {self.describe()}"
        if self.integer and not float(value).is_integer():
            return f"{where} = {value!r} is not an integer; allowed {self.describe()}"
        v = float(value)
        if not math.isfinite(v):
            return f"{where} = {value!r} is not finite; allowed {self.describe()}"
        below = v <= self.low if self.low_open else v < self.low
        above = v >= self.high if self.high_open else v > self.high
        if below or above:
            return f"{where} = {value!r} is out of range; allowed {self.describe()}"
        return None


def check_point(where: str, value: Any, limit_m: float) -> str | None:
    """The message for ``value`` if it is not a finite 3-vector within +/-limit_m, else None."""
    if not isinstance(value, (list, tuple)) or len(value) != 3:
        return f"{where} = {value!r} must be a list of 3 coordinates in m"
    for coord in value:
        if (
            isinstance(coord, bool)
            or not isinstance(coord, (int, float))
            or not math.isfinite(coord)
        ):
            return f"{where} = {value!r} has a non-finite or non-numeric coordinate"
        if abs(coord) > limit_m:
            return f"{where} = {value!r} has a coordinate outside [-{limit_m:g}, {limit_m:g}] m"
    return None
