"""The compiled kernels of the sine trajectories of wdpr.trajectories: a sample, and many."""

from __future__ import annotations

import math

import numpy as np

from wdpr.jit import kernel


@kernel
def sine_into(
    centre: np.ndarray, amplitude: np.ndarray, omega: float, t: float, out: np.ndarray
) -> None:
    """out = [c + a sin(w t), a w cos(w t), -a w^2 sin(w t)] per axis, out of shape (3 n,)."""
    n = centre.shape[0]
    s, c = math.sin(omega * t), math.cos(omega * t)
    for k in range(n):
        out[k] = centre[k] + amplitude[k] * s
        out[n + k] = amplitude[k] * omega * c
        out[2 * n + k] = -amplitude[k] * omega * omega * s


@kernel
def sine_many(
    centre: np.ndarray, amplitude: np.ndarray, omega: float, times: np.ndarray, out: np.ndarray
) -> None:
    """Row i of ``out`` (len(times), 3 n) = :func:`sine_into` at times[i]."""
    for i in range(times.shape[0]):
        sine_into(centre, amplitude, omega, times[i], out[i])
