"""The plant FMU's interface: every variable, its unit, default and allowed range.

Defaults come from the packaged parameter files (wdpr/data/physical.toml) so that the FMU and
the core never disagree. Names carry units, as everywhere in this project.
"""

from __future__ import annotations

from fmu_runtime.variables import (
    POSE_UNITS,
    RATE_UNITS,
    WRENCH_UNITS,
    Causality,
    Var,
    VarType,
    axes,
    vector,
)
from wdpr.params import load_physical_params
from wdpr.trajectories import NOMINAL_POSE

WIRE_MODELS = ("elastic", "rigid")
# the causality letters of the table below
P, I, O = Causality.parameter, Causality.input, Causality.output  # noqa: E741
N_WIRES = 8
_params = load_physical_params()
_ee, _drive, _wire = _params.end_effector, _params.drive, _params.wire


PARAMETERS = [
    Var(
        "geometry",
        P,
        VarType.string,
        "feasible",
        description="geometry variant (wdpr/data/geometry/<name>.toml)",
    ),
    Var(
        "wire_model",
        P,
        VarType.string,
        "elastic",
        description="'elastic' (unilateral, wires go slack) or 'rigid' (bilateral, the paper's)",
        choices=WIRE_MODELS,
    ),
    Var(
        "mass_kg",
        P,
        start=_ee.mass_kg,
        unit="kg",
        min=1e-3,
        max=1000.0,
        description="end-effector mass",
    ),
    Var(
        "inertia_xx_kg_m2",
        P,
        start=_ee.inertia_xx_kg_m2,
        unit="kg.m2",
        min=1e-6,
        max=100.0,
        description="principal inertia about body x",
    ),
    Var(
        "inertia_yy_kg_m2",
        P,
        start=_ee.inertia_yy_kg_m2,
        unit="kg.m2",
        min=1e-6,
        max=100.0,
        description="principal inertia about body y",
    ),
    Var(
        "inertia_zz_kg_m2",
        P,
        start=_ee.inertia_zz_kg_m2,
        unit="kg.m2",
        min=1e-6,
        max=100.0,
        description="principal inertia about body z",
    ),
    Var(
        "motor_inertia_kg_m2",
        P,
        start=_drive.motor_inertia_kg_m2,
        unit="kg.m2",
        min=1e-8,
        max=1.0,
        description="M0, rotor + screw inertia",
    ),
    Var(
        "motor_damping_N_m_s_per_rad",
        P,
        start=_drive.motor_damping_N_m_s_per_rad,
        unit="N.m.s/rad",
        min=0.0,
        max=10.0,
        description="D0, viscous friction",
    ),
    Var(
        "screw_lead_m",
        P,
        start=_drive.screw_lead_m,
        unit="m",
        min=1e-4,
        max=0.1,
        description="ball-screw lead (mu = lead / 2 pi)",
    ),
    Var(
        "wire_EA_N",
        P,
        start=_wire.axial_stiffness_EA_N,
        unit="N",
        min=1.0,
        max=1e9,
        description="wire axial stiffness EA (k = EA / rest length)",
    ),
    Var(
        "wire_damping_N_s_per_m",
        P,
        start=_wire.damping_N_s_per_m,
        unit="N.s/m",
        min=0.0,
        max=1e6,
        description="wire stretch damping",
    ),
    Var(
        "gravity_m_per_s2",
        P,
        start=_params.environment.gravity_m_per_s2,
        unit="m/s2",
        min=0.0,
        max=100.0,
        description="gravity, along -z",
    ),
    Var(
        "elastic_substep_s",
        P,
        start=_params.integration.elastic_substep_s,
        unit="s",
        min=1e-6,
        max=1e-2,
        description="largest RK4 sub-step, elastic wires",
    ),
    Var(
        "rigid_substep_s",
        P,
        start=_params.integration.rigid_substep_s,
        unit="s",
        min=1e-6,
        max=1e-2,
        description="largest RK4 sub-step, rigid wires",
    ),
    Var(
        "pretension_min_N",
        P,
        start=_wire.tension_min_N,
        unit="N",
        min=0.0,
        max=1e5,
        description="lowest tension of the initial equilibrium (elastic)",
    ),
    Var(
        "pretension_max_N",
        P,
        start=_wire.tension_max_N,
        unit="N",
        min=1e-3,
        max=1e6,
        description="highest tension of the initial equilibrium (elastic)",
    ),
    *axes(
        "X0", P, POSE_UNITS, "initial pose (static equilibrium)", NOMINAL_POSE, min=-5.0, max=5.0
    ),
    *axes(
        "dX0",
        P,
        RATE_UNITS,
        "initial pose rate (0: at rest; else the motors move with it)",
        [0.0] * 6,
        min=-10.0,
        max=10.0,
    ),
]
INPUTS = [
    *vector("tau", N_WIRES, I, 0.0, "N.m", "motor torque"),
    *axes(
        "w_ext",
        I,
        WRENCH_UNITS,
        "external wrench on the end effector about its centre of mass, world axes",
        [0.0] * 6,
    ),
]
# Outputs in the order wdpr.plant.plant_outputs writes them, then the rest.
OUTPUTS = [
    *axes("X", O, POSE_UNITS, "pose"),
    *axes("dX", O, RATE_UNITS, "pose rate"),
    *vector("theta", N_WIRES, O, None, "rad", "motor angle (positive reels in)"),
    *vector("dtheta", N_WIRES, O, None, "rad/s", "motor speed"),
    *vector("T", N_WIRES, O, None, "N", "wire tension"),
    *vector("L", N_WIRES, O, None, "m", "wire length, platform point to pulley"),
    *vector("tau_hold", N_WIRES, O, None, "N.m", "motor torques that hold the initial equilibrium"),
    Var(
        "n_slack",
        O,
        VarType.integer,
        description="elastic: wires at zero tension; rigid: wires whose tension is negative",
    ),
]
VARIABLES = PARAMETERS + INPUTS + OUTPUTS
