"""Exceptions of the WDPR core, under one root so callers can catch all of them at once."""

from __future__ import annotations


class WdprError(Exception):
    """Root of every error raised by the WDPR core."""


class ParameterError(WdprError, ValueError):
    """One or more parameters are missing, of the wrong type or out of range.

    ``problems`` lists every problem found, each naming file, key, value and allowed range, so
    that a user fixes a parameter file in one pass rather than one error at a time. The message
    is one line a problem.
    """

    def __init__(self, problems: list[str]) -> None:
        self.problems = list(problems)
        super().__init__("\n".join(self.problems))


class InfeasibleTensionError(WdprError, ArithmeticError):
    """No wire tensions within the bounds can produce the wrench the platform needs.

    ``margin_N`` is the best achievable tension margin (negative: the bounds would have to be
    widened by that many newtons for a solution to exist).
    """

    def __init__(self, message: str, margin_N: float) -> None:
        self.margin_N = float(margin_N)
        super().__init__(f"{message} (best tension margin {self.margin_N:.3f} N)")


class ForwardKinematicsError(WdprError, ArithmeticError):
    """The pose could not be recovered from the measured wire lengths."""

    def __init__(self, message: str, residual_m: float, iterations: int) -> None:
        self.residual_m = float(residual_m)
        self.iterations = int(iterations)
        super().__init__(
            f"{message} (residual RMS {self.residual_m:.3e} m after {self.iterations} iterations)"
        )
