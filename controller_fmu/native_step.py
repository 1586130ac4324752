"""RBFAdaptivePD's doStep compiled for the C layer (see fmu_runtime.native): what
RBFAdaptivePD.step does, with what needs Python (the first saturation's warning, the changes of
tension feasibility, the non-finite torque error) left to RBFAdaptivePD.finish_step."""

from __future__ import annotations

import numpy as np
from numba import cfunc

from fmu_runtime.native import (
    DONE,
    FINISH_IN_PYTHON,
    STEP_SIGNATURE,
    ArgumentPointer,
    ArgumentTable,
    bytes_at,
    flag_at,
    matrix_at,
    plant_model_at,
    scalar_at,
    vector_at,
)
from wdpr.controller import ControllerGains, control_step
from wdpr.jit import inline_kernel
from wdpr.model import PlantModel

# the slots of the argument table, in the order argument_table adds them
(
    XD,
    DXD,
    DDXD,
    X,
    DX,
    DTHETA,
    XI,
    MEMORY,
    TAU,
    T_CMD,
    Z_HAT,
    E,
    ZETA,
    REALS,
    BOOLEANS,
    SCALAR_AT,
    COUNTERS,
    LAST,
    GAINS,
) = range(19)
MODEL = GAINS + len(ControllerGains._fields)
WEIGHT_NORM, MARGIN, FEASIBLE, SATURATED = range(4)  # the scalar outputs, in SCALAR_AT
# LAST: the law's (saturated, feasible, margin, weight norm, finite) when Python finishes the step


def argument_table(
    inputs: tuple[np.ndarray, ...],
    xi: np.ndarray,
    memory: np.ndarray,
    results: tuple[np.ndarray, ...],
    reals: np.ndarray,
    booleans: np.ndarray,
    scalar_at_: np.ndarray,
    counters: np.ndarray,
    last: np.ndarray,
    gains: ControllerGains,
    model: PlantModel,
) -> ArgumentTable:
    """``inputs``: the views Xd, dXd, ddXd, X, dX, dtheta; ``memory``: the law's memory between
    steps (wdpr.uncertainty); ``results``: tau, T_cmd, z_hat, e, zeta;
    ``reals``, ``booleans``: the FMU's value arrays, the scalar outputs at ``scalar_at_``
    (weight_norm, tension_margin_N in reals, tensions_feasible, saturated in booleans);
    ``counters``: [saturations, infeasible (0 or 1)]; ``last``: 5 floats."""
    table = ArgumentTable()
    for value in (
        *inputs,
        xi,
        memory,
        *results,
        reals,
        booleans.view(np.uint8),
        scalar_at_,
        counters,
        last,
    ):
        table.add(value)
    table.add_all(gains)
    table.add_all(model)
    return table


@inline_kernel
def controller_gains_at(table: ArgumentPointer, k: int) -> ControllerGains:
    """The ControllerGains packed by ``add_all(gains)`` from slot k (its fields in order)."""
    return ControllerGains(
        vector_at(table, k),
        vector_at(table, k + 1),
        matrix_at(table, k + 2),
        matrix_at(table, k + 3),
        vector_at(table, k + 4),
        matrix_at(table, k + 5),
        scalar_at(table, k + 6),
        vector_at(table, k + 7),
        scalar_at(table, k + 8),
        flag_at(table, k + 9),
        flag_at(table, k + 10),
        scalar_at(table, k + 11),
        scalar_at(table, k + 12),
        flag_at(table, k + 13),
        scalar_at(table, k + 14),
        flag_at(table, k + 15),
        flag_at(table, k + 16),
        scalar_at(table, k + 17),
        scalar_at(table, k + 18),
    )


@cfunc(STEP_SIGNATURE, cache=True)  # a cfunc is always nopython
def controller_step(table: ArgumentPointer, t: float, h: float) -> int:
    saturated, feasible, margin, weight_norm, finite = control_step(
        vector_at(table, XD),
        vector_at(table, DXD),
        vector_at(table, DDXD),
        vector_at(table, X),
        vector_at(table, DX),
        vector_at(table, DTHETA),
        matrix_at(table, XI),
        vector_at(table, MEMORY),
        controller_gains_at(table, GAINS),
        plant_model_at(table, MODEL),
        h,
        vector_at(table, TAU),
        vector_at(table, T_CMD),
        vector_at(table, Z_HAT),
        vector_at(table, E),
        vector_at(table, ZETA),
    )
    counters = vector_at(table, COUNTERS)
    infeasible = counters[1] != 0.0
    # a message: Python words it
    if not finite or (saturated and counters[0] == 0.0) or feasible == infeasible:
        last = vector_at(table, LAST)
        last[0], last[1], last[2], last[3], last[4] = (
            saturated,
            feasible,
            margin,
            weight_norm,
            finite,
        )
        return FINISH_IN_PYTHON
    at = vector_at(table, SCALAR_AT)
    reals, booleans = vector_at(table, REALS), bytes_at(table, BOOLEANS)
    reals[int(at[WEIGHT_NORM])] = weight_norm
    reals[int(at[MARGIN])] = margin
    booleans[int(at[FEASIBLE])] = feasible
    booleans[int(at[SATURATED])] = saturated
    counters[0] += saturated
    return DONE
