"""Desired trajectories with analytic first and second derivatives.

* ``paper-6dof``, eq. (36) as ERRATA.md reads it (metres, radians, roll-pitch-yaw):
  Xd = [a sin t, a sin t, a sin t - 0.582, b sin t, b sin t, b sin t], a = 0.2 m, b = pi/6 rad.
* ``prototype-1dof``, section 6: Xd = [a sin t, 0, -0.582, 0, 0, 0].

The amplitudes are parameters so that a feasibility study can shrink them. The compiled
kernels that evaluate them are in wdpr.trajectory_kernels, imported when a trajectory is
evaluated: reading the catalogue (a report does) does not start numba.
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

NOMINAL_POSE = np.array([0.0, 0.0, -0.582, 0.0, 0.0, 0.0])  # paper, eq. (36) and section 6
PAPER_TRANSLATION_AMPLITUDE_M = 0.2
PAPER_ATTITUDE_AMPLITUDE_RAD = math.pi / 6
ANGULAR_FREQUENCY_RAD_PER_S = 1.0


@dataclass(frozen=True)
class SineTrajectory:
    """Xd(t) = centre + amplitude * sin(omega t), per axis."""

    name: str
    centre: np.ndarray  # (6,)
    amplitude: np.ndarray  # (6,) m and rad
    omega_rad_per_s: float = ANGULAR_FREQUENCY_RAD_PER_S

    @property
    def period_s(self) -> float:
        return 2.0 * math.pi / self.omega_rad_per_s

    def evaluate(self, t_s: float | np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(Xd, Xd', Xd''), each of shape (6,) for scalar t or (n, 6) for an array of n times
        (t.shape + (6,) in general); the same kernel as :meth:`sampler`."""
        from wdpr.trajectory_kernels import sine_many

        t = np.asarray(t_s, dtype=np.float64)
        n = self.centre.shape[0]
        out = np.empty((t.size, 3 * n))
        sine_many(self.centre, self.amplitude, self.omega_rad_per_s, t.ravel(), out)
        out = out.reshape((*t.shape, 3 * n))
        # contiguous, as numba wants
        return (out[..., :n].copy(), out[..., n : 2 * n].copy(), out[..., 2 * n :].copy())

    def sampler(self, out: np.ndarray) -> Callable[[float], None]:
        """``f(t)`` writes [Xd, Xd', Xd''] at time t into this one ``out`` (contiguous float64,
        3 n): :meth:`evaluate` for a sampled loop, without its arrays, through the kernel's
        compiled entry point (0.3 us a sample)."""
        from wdpr.jit import specialized
        from wdpr.trajectory_kernels import sine_into

        centre, amplitude, omega = self.centre, self.amplitude, float(self.omega_rad_per_s)
        entry = specialized(sine_into, centre, amplitude, omega, 0.0, out)
        return lambda t_s: entry(centre, amplitude, omega, t_s, out)


def paper_6dof(
    translation_amplitude_m: float = PAPER_TRANSLATION_AMPLITUDE_M,
    attitude_amplitude_rad: float = PAPER_ATTITUDE_AMPLITUDE_RAD,
) -> SineTrajectory:
    a, b = translation_amplitude_m, attitude_amplitude_rad
    return SineTrajectory("paper-6dof", NOMINAL_POSE.copy(), np.array([a, a, a, b, b, b]))


def prototype_1dof(
    translation_amplitude_m: float = PAPER_TRANSLATION_AMPLITUDE_M,
) -> SineTrajectory:
    return SineTrajectory(
        "prototype-1dof", NOMINAL_POSE.copy(), np.array([translation_amplitude_m, 0, 0, 0, 0, 0])
    )


TRAJECTORIES = {"paper-6dof": paper_6dof, "prototype-1dof": prototype_1dof}


def amplitudes_taken(name: str, values: Mapping[str, float]) -> dict[str, float]:
    """Of ``values``, the amplitudes the trajectory ``name`` takes (prototype-1dof has no
    rotation): what amplitude parameters that every trajectory is given (the trajectory FMU's)
    mean for this one."""
    takes = inspect.signature(TRAJECTORIES[name]).parameters
    return {k: float(v) for k, v in values.items() if k in takes}


def trajectory_by_name(name: str, **amplitudes: float) -> SineTrajectory:
    from wdpr.errors import ParameterError

    if name not in TRAJECTORIES:
        raise ParameterError([f"trajectory {name!r} is unknown; available: {sorted(TRAJECTORIES)}"])
    return TRAJECTORIES[name](**amplitudes)
