"""The disturbance FMU's interface (eq. 34-35): an FMU of its own so that a whole co-simulation
can be handed to another tool as FMUs only (``wdpr-cosim export-ssp``). Names carry units."""

from __future__ import annotations

from fmu_runtime.variables import (
    AXES,
    POSE_UNITS,
    RATE_UNITS,
    WRENCH_UNITS,
    Causality,
    Var,
    VarType,
    axes,
)
from wdpr.disturbance import PAPER_COEFFICIENTS
from wdpr.params import load_physical_params

# the causality letters of the tables below
P, I, O = Causality.parameter, Causality.input, Causality.output  # noqa: E741
_params = load_physical_params()

VARIABLES = [
    *(
        Var(
            f"d{k + 1}",
            P,
            start=PAPER_COEFFICIENTS[k],
            description=f"eq. (34) coefficient d{k + 1} (of d1 + d2 |e| + d3 |e'|)",
        )
        for k in range(3)
    ),
    Var(
        "include_weight",
        P,
        VarType.boolean,
        False,
        description="add eq. (35)'s +m g on z (the plant has its gravity already)",
    ),
    Var(
        "mass_kg",
        P,
        start=_params.end_effector.mass_kg,
        unit="kg",
        min=0.0,
        max=1000.0,
        description="the mass of eq. (35)'s weight",
    ),
    Var(
        "gravity_m_per_s2",
        P,
        start=_params.environment.gravity_m_per_s2,
        unit="m/s2",
        min=0.0,
        max=100.0,
        description="the gravity of eq. (35)'s weight",
    ),
    *(
        Var(
            f"axis_scales[{k + 1}]",
            P,
            start=1.0,
            description=f"scale of the wrench on axis {k + 1} ({AXES})",
        )
        for k in range(6)
    ),
    *axes("Xd", I, POSE_UNITS, "desired pose"),
    *axes("dXd", I, RATE_UNITS, "desired pose rate"),
    *axes("X", I, POSE_UNITS, "measured pose"),
    *axes("dX", I, RATE_UNITS, "measured pose rate"),
    *axes("w", O, WRENCH_UNITS, "external wrench on the model at the step's start"),
]
