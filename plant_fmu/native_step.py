"""WDPRPlant's doStep compiled for the C layer (see fmu_runtime.native): what WDPRPlant.step
does, with the two things that need Python, the slack warning and the divergence error, left to
WDPRPlant.finish_step."""

from __future__ import annotations

import numpy as np
from numba import cfunc

from fmu_runtime.native import (
    DONE,
    FINISH_IN_PYTHON,
    STEP_SIGNATURE,
    ArgumentPointer,
    ArgumentTable,
    flag_at,
    integers_at,
    plant_model_at,
    scalar_at,
    vector_at,
)
from wdpr.plant import Plant, step_with_outputs

# the slots of the argument table, in the order argument_table adds them
(
    TAU_IN,
    W_IN,
    Y,
    TAU,
    W_EXT,
    REST0,
    TENSIONS,
    OUTPUTS,
    CLOCK,
    SLACK,
    INTEGERS,
    N_SLACK_AT,
    RIGID,
    MAX_SUBSTEP,
    MODEL,
) = range(15)


def argument_table(
    plant: Plant,
    tau_in: np.ndarray,
    w_in: np.ndarray,
    outputs: np.ndarray,
    slack: np.ndarray,
    integers: np.ndarray,
    n_slack_at: int,
) -> ArgumentTable:
    """``tau_in``, ``w_in``: the FMU's input values; ``outputs``: its output block (bound to the
    plant); ``slack``: int64 [published slack bits, bits of the last step]; ``integers``: the
    FMU's Integer values, n_slack at ``n_slack_at``."""
    table = ArgumentTable()
    tau, w_ext = plant.held_inputs()
    for value in (
        tau_in,
        w_in,
        plant.y,
        tau,
        w_ext,
        plant.rest0_m,
        plant.tension_N,
        outputs,
        plant.clock_s,
        slack,
        integers,
        float(n_slack_at),
        plant.rigid,
        plant.max_substep_s,
    ):
        table.add(value)
    table.add_all(plant.model)
    return table


@cfunc(STEP_SIGNATURE, cache=True)  # a cfunc is always nopython
def plant_step(table: ArgumentPointer, t: float, h: float) -> int:
    tau_in, tau = vector_at(table, TAU_IN), vector_at(table, TAU)
    w_in, w_ext = vector_at(table, W_IN), vector_at(table, W_EXT)
    for i in range(tau.shape[0]):
        tau[i] = tau_in[i]
    for i in range(w_ext.shape[0]):
        w_ext[i] = w_in[i]
    bits = step_with_outputs(
        vector_at(table, Y),
        tau,
        w_ext,
        plant_model_at(table, MODEL),
        vector_at(table, REST0),
        flag_at(table, RIGID),
        h,
        scalar_at(table, MAX_SUBSTEP),
        vector_at(table, TENSIONS),
        vector_at(table, OUTPUTS),
    )
    vector_at(table, CLOCK)[0] += h
    slack = integers_at(table, SLACK)
    slack[1] = bits
    if bits < 0 or bits & ~slack[0]:  # diverged, or a wire newly slack: Python words it
        return FINISH_IN_PYTHON
    count = 0
    for i in range(tau.shape[0]):
        count += (bits >> i) & 1
    integers_at(table, INTEGERS)[int(scalar_at(table, N_SLACK_AT))] = count
    slack[0] = bits
    return DONE
