"""WDPRTrajectory's doStep compiled for the C layer (see fmu_runtime.native): the sample of a
sine trajectory (``wdpr.trajectory_kernels.sine_into``) at the step's start. The master's own
trajectory block (orchestrator.cosim.blocks) steps through the same function in its compiled
loop."""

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
from wdpr.trajectories import SineTrajectory
from wdpr.trajectory_kernels import sine_into

# the slots of the argument table, in the order sine_plan adds them
CENTRE, AMPLITUDE, OMEGA, OUT = range(4)


@cfunc(STEP_SIGNATURE, cache=True)  # a cfunc is always nopython
def sine_step(table: ArgumentPointer, t: float, h: float) -> int:
    sine_into(
        vector_at(table, CENTRE),
        vector_at(table, AMPLITUDE),
        scalar_at(table, OMEGA),
        t,
        vector_at(table, OUT),
    )
    return DONE


def sine_plan(trajectory: SineTrajectory, out: np.ndarray) -> tuple[int, ArgumentTable]:
    """(the step's address, its argument table) for ``trajectory`` sampled into ``out``
    ([Xd, dXd, ddXd], contiguous float64)."""
    table = ArgumentTable()
    table.add_all((trajectory.centre, trajectory.amplitude, trajectory.omega_rad_per_s, out))
    return compiled_address(sine_step), table
