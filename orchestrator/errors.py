"""Errors of the co-simulation master, under the project's root error."""

from __future__ import annotations

from wdpr.errors import WdprError


class ScenarioError(WdprError, ValueError):
    """A scenario file is wrong; ``problems`` lists every problem, each naming file and key."""

    def __init__(self, problems: list[str]) -> None:
        self.problems = list(problems)
        super().__init__(f"{len(self.problems)} scenario problem(s):\n  - " + "\n  - ".join(self.problems))


class CosimError(WdprError, RuntimeError):
    """A component failed during the run: names the component, the call and the time."""

    def __init__(self, component: str, function: str, time_s: float, detail: str) -> None:
        self.component, self.function, self.time_s = component, function, time_s
        super().__init__(f"{component}: {function} failed at t = {time_s:.6f} s: {detail}")
