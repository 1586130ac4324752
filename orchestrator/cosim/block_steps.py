"""The signal blocks' steps as C functions (numba cfuncs of fmu_runtime.native's signature), for
the master's compiled loop: the trajectory's sample (``sine_into``) and the disturbance's
evaluation (``disturbance_into``), the same kernels the blocks' Python ``advance`` calls, with
their arguments read from an argument table. Compiled once and cached by numba.
"""

from __future__ import annotations

import numpy as np
from numba import cfunc

from fmu_runtime.native import (
    DONE,
    STEP_SIGNATURE,
    ArgumentPointer,
    ArgumentTable,
    compiled_address,
    scalar_at,
    vector_at,
)
from wdpr.disturbance import disturbance_into
from wdpr.trajectories import sine_into


@cfunc(STEP_SIGNATURE, cache=True)  # a cfunc is always nopython
def sine_step(table: ArgumentPointer, t: float, h: float) -> int:
    """Slots: centre, amplitude, omega, out."""
    sine_into(vector_at(table, 0), vector_at(table, 1), scalar_at(table, 2), t, vector_at(table, 3))
    return DONE


@cfunc(STEP_SIGNATURE, cache=True)
def disturbance_step(table: ArgumentPointer, t: float, h: float) -> int:
    """Slots: Xd, dXd, X, dX, d1, d2, d3, weight_N, scales, out."""
    disturbance_into(
        vector_at(table, 0),
        vector_at(table, 1),
        vector_at(table, 2),
        vector_at(table, 3),
        scalar_at(table, 4),
        scalar_at(table, 5),
        scalar_at(table, 6),
        scalar_at(table, 7),
        vector_at(table, 8),
        vector_at(table, 9),
    )
    return DONE


def sine_plan(
    centre: np.ndarray, amplitude: np.ndarray, omega: float, out: np.ndarray
) -> tuple[int, ArgumentTable]:
    """(the step's address, its argument table) for a sine trajectory sampled into ``out``."""
    table = ArgumentTable()
    for value in (centre, amplitude, float(omega), out):
        table.add(value)
    return compiled_address(sine_step), table


def disturbance_plan(*arguments: object) -> tuple[int, ArgumentTable]:
    """(the step's address, its argument table) for ``disturbance_into(*arguments)``."""
    table = ArgumentTable()
    for value in arguments:
        table.add(value)
    return compiled_address(disturbance_step), table
