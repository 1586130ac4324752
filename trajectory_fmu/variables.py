"""The trajectory FMU's interface (eq. 36, or the prototype's 1-DOF sine): an FMU of its own so
that a whole co-simulation can be handed to another tool as FMUs only (``wdpr-cosim
export-ssp``). Names carry units."""

from __future__ import annotations

from fmu_runtime.variables import (
    ACCEL_UNITS,
    POSE_UNITS,
    RATE_UNITS,
    Causality,
    Var,
    VarType,
    axes,
)
from wdpr.params import load_physical_params
from wdpr.trajectories import (
    PAPER_ATTITUDE_AMPLITUDE_RAD,
    PAPER_TRANSLATION_AMPLITUDE_M,
    TRAJECTORIES,
)

# the causality letters of the tables below
P, I, O = Causality.parameter, Causality.input, Causality.output  # noqa: E741
_params = load_physical_params()

VARIABLES = [
    Var(
        "trajectory",
        P,
        VarType.string,
        "paper-6dof",
        description="the desired motion: 'paper-6dof' (eq. 36) or 'prototype-1dof' (section 6)",
        choices=tuple(sorted(TRAJECTORIES)),
    ),
    Var(
        "translation_amplitude_m",
        P,
        start=PAPER_TRANSLATION_AMPLITUDE_M,
        unit="m",
        min=0.0,
        max=10.0,
        description="amplitude of the translations",
    ),
    Var(
        "attitude_amplitude_rad",
        P,
        start=PAPER_ATTITUDE_AMPLITUDE_RAD,
        unit="rad",
        min=0.0,
        max=3.2,
        description="amplitude of the rotations (paper-6dof only; prototype-1dof has none)",
    ),
    *axes("Xd", O, POSE_UNITS, "desired pose at the step's start"),
    *axes("dXd", O, RATE_UNITS, "desired pose rate at the step's start"),
    *axes("ddXd", O, ACCEL_UNITS, "desired pose acceleration at the step's start"),
]
