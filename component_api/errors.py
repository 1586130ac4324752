"""The errors of a co-simulation's configuration and run, under the project's root error."""

from __future__ import annotations

import math
from typing import Any

from wdpr.errors import WdprError


def one_line(text: object) -> str:
    """A message of several lines (an FMU's list of problems) as one: its lines joined by spaces."""
    return " ".join(line.strip() for line in str(text).splitlines() if line.strip())


class ScenarioError(WdprError, ValueError):
    """A scenario file is wrong; ``problems`` lists every problem, each naming file and key."""

    def __init__(self, problems: list[str]) -> None:
        self.problems = list(problems)
        # one line a problem, each naming its file and key
        super().__init__("\n".join(self.problems))


class CosimError(WdprError, RuntimeError):
    """A component failed during the run: names the component, the call and the time."""

    def __init__(self, component: str, function: str, time_s: float, detail: str) -> None:
        self.component, self.function, self.time_s = component, function, time_s
        super().__init__(f"{component}: {function} failed at t = {time_s:.6f} s: {detail}")


def option_number(
    component: str, key: str, value: Any, unit: str = "", above: float | None = None
) -> float:
    """A component option ``value`` as a float, or a ScenarioError naming the option, its value
    and what is allowed: a finite number (of ``unit``), above ``above`` when given."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        number = math.nan
    if (
        isinstance(value, bool)
        or not math.isfinite(number)
        or (above is not None and not number > above)
    ):
        allowed = (
            "a finite number"
            + (f" of {unit}" if unit else "")
            + (f" > {above:g}" if above is not None else "")
        )
        raise ScenarioError([f"components.{component}.{key} = {value!r} must be {allowed}"])
    return number
