"""WDPRDisturbance's doStep compiled for the C layer (see fmu_runtime.native): eq. (34)-(35)
(``wdpr.disturbance.disturbance_into``) of the inputs at the step's start. The master's own
disturbance block (orchestrator.cosim.blocks) steps through the same function in its compiled
loop."""

from __future__ import annotations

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

# the slots of the argument table: disturbance_into's arguments, in its order
XD, DXD, X, DX, D1, D2, D3, WEIGHT_N, SCALES, OUT = range(10)


@cfunc(STEP_SIGNATURE, cache=True)  # a cfunc is always nopython
def disturbance_step(table: ArgumentPointer, t: float, h: float) -> int:
    disturbance_into(
        vector_at(table, XD),
        vector_at(table, DXD),
        vector_at(table, X),
        vector_at(table, DX),
        scalar_at(table, D1),
        scalar_at(table, D2),
        scalar_at(table, D3),
        scalar_at(table, WEIGHT_N),
        vector_at(table, SCALES),
        vector_at(table, OUT),
    )
    return DONE


def disturbance_plan(*arguments: object) -> tuple[int, ArgumentTable]:
    """(the step's address, its argument table) for ``disturbance_into(*arguments)``: Xd, dXd,
    X, dX (views the step reads), d1, d2, d3, weight_N (fixed numbers), the per-axis scales and
    the wrench's out array."""
    if len(arguments) != OUT + 1:
        raise ValueError(f"disturbance_plan: {len(arguments)} arguments, needs {OUT + 1}")
    table = ArgumentTable()
    table.add_all(arguments)
    return compiled_address(disturbance_step), table
