"""The controller FMU's interface: inputs, outputs and every tuning knob, with units and ranges."""

from __future__ import annotations

from fmu_runtime.variables import (
    ACCEL_UNITS,
    POSE_UNITS,
    RATE_UNITS,
    Causality,
    Var,
    VarType,
    axes,
    vector,
)
from wdpr.controller_options import MODES, PAPER_KD, PAPER_KP, RBF_INPUTS, TENSION_HANDLING
from wdpr.params import load_physical_params

# the causality letters of the table below
P, I, O = Causality.parameter, Causality.input, Causality.output  # noqa: E741
N_WIRES = 8
NOMINAL_PARAMETERS = {  # FMU parameter -> parameter-file key of the
    # controller's own model (also read by the report)
    "nominal_mass_kg": "end_effector.mass_kg",
    "nominal_inertia_xx_kg_m2": "end_effector.inertia_xx_kg_m2",
    "nominal_inertia_yy_kg_m2": "end_effector.inertia_yy_kg_m2",
    "nominal_inertia_zz_kg_m2": "end_effector.inertia_zz_kg_m2",
    "nominal_motor_inertia_kg_m2": "drive.motor_inertia_kg_m2",
    "nominal_motor_damping_N_m_s_per_rad": "drive.motor_damping_N_m_s_per_rad",
    "nominal_screw_lead_m": "drive.screw_lead_m",
    "nominal_gravity_m_per_s2": "environment.gravity_m_per_s2",
}
_params = load_physical_params()
_ee, _drive, _wire = _params.end_effector, _params.drive, _params.wire
ZETA_UNITS = ["N.m"] * 6  # eq. (4) is written in torque units: J^T tau + D

PARAMETERS = [
    Var(
        "mode",
        P,
        VarType.string,
        "rbf_pd",
        description="'rbf_pd' (the paper), 'rbf_pd_composite' (plus the prediction "
        "term of composite adaptation), 'pd' (z_hat = 0) or 'computed_torque'",
        choices=MODES,
    ),
    Var(
        "tension_handling",
        P,
        VarType.string,
        "bounded",
        description="'pseudo_inverse' (eq. 15 as printed) or 'bounded'",
        choices=TENSION_HANDLING,
    ),
    Var(
        "geometry",
        P,
        VarType.string,
        "feasible",
        description="geometry variant of the controller's model",
    ),
    Var(
        "compensate_gravity",
        P,
        VarType.boolean,
        True,
        description="subtract the nominal weight (the paper leaves it to the network)",
    ),
    *[
        Var(
            f"Kp[{i + 1}]",
            P,
            start=float(PAPER_KP[i]),
            unit="1/s2",
            min=0.0,
            max=1e8,
            description="proportional gain, eq. (33)",
        )
        for i in range(6)
    ],
    *[
        Var(
            f"Kd[{i + 1}]",
            P,
            start=float(PAPER_KD[i]),
            unit="1/s",
            min=0.0,
            max=1e6,
            description="derivative gain, eq. (33)",
        )
        for i in range(6)
    ],
    Var(
        "gamma",
        P,
        start=20.0,
        unit="1/s",
        min=0.0,
        max=1e6,
        description="adaptation rate (see wdpr.controller)",
    ),
    Var(
        "q_lyapunov",
        P,
        start=50.0,
        min=1e-9,
        max=1e9,
        description="weight q of the errors in Q (P K1 + K1^T P = -Q)",
    ),
    Var(
        "q_rate_weight",
        P,
        start=1.0,
        min=1e-9,
        max=1e9,
        description="weight of the rates in Q, times q / Kp",
    ),
    Var(
        "sigma_emod",
        P,
        start=0.0,
        unit="1/s",
        min=0.0,
        max=1e6,
        description="e-modification leakage rate per unit normalised error (0: off)",
    ),
    Var(
        "rbf_pose_scale",
        P,
        start=2e-3,
        unit="m",
        min=1e-9,
        max=10.0,
        description="centre spacing on pose errors (m and rad)",
    ),
    Var(
        "rbf_rate_scale",
        P,
        start=2e-2,
        unit="m/s",
        min=1e-9,
        max=100.0,
        description="centre spacing on pose-rate errors",
    ),
    *[
        Var(
            f"rbf_width[{j + 1}]",
            P,
            start=0.05,
            min=1e-9,
            max=100.0,
            description="Gaussian width b_j (rbf_inputs 'raw')",
        )
        for j in range(5)
    ],
    Var(
        "rbf_inputs",
        P,
        VarType.string,
        "raw",
        description="'raw' (x itself, the paper) or 'normalised' "
        "(tanh(x / scale): every node answers at any error)",
        choices=RBF_INPUTS,
    ),
    Var(
        "rbf_normalised_width",
        P,
        start=3.0,
        min=1e-3,
        max=100.0,
        description="Gaussian width of every node on normalised inputs (the textbook's 3)",
    ),
    Var(
        "gamma_composite",
        P,
        start=1000.0,
        unit="1/s",
        min=0.0,
        max=1e5,
        description="rate of the prediction term "
        "(mode 'rbf_pd_composite'; stable below about 2 / step)",
    ),
    Var(
        "composite_filter_rate_per_s",
        P,
        start=2000.0,
        unit="1/s",
        min=1e-3,
        max=1e6,
        description="lambda of the prediction term's filter lambda / (s + lambda)",
    ),
    Var(
        "motor_damping_N_m_s_per_rad",
        P,
        start=0.0,
        unit="N.m.s/rad",
        min=0.0,
        max=100.0,
        description="Kv of the collocated motor-speed damping (0: off, the paper); needs dtheta",
    ),
    Var(
        "torque_limit_N_m",
        P,
        start=_drive.torque_limit_N_m,
        unit="N.m",
        min=1e-6,
        max=100.0,
        description="motor torque limit (paper: 640 N.mm)",
    ),
    Var(
        "tension_min_N",
        P,
        start=_wire.tension_min_N,
        unit="N",
        min=0.0,
        max=1e5,
        description="lowest commanded tension (bounded)",
    ),
    Var(
        "tension_max_N",
        P,
        start=_wire.tension_max_N,
        unit="N",
        min=1e-3,
        max=1e6,
        description="highest commanded tension (bounded)",
    ),
    Var(
        "nominal_mass_kg",
        P,
        start=_ee.mass_kg,
        unit="kg",
        min=1e-3,
        max=1000.0,
        description="controller's own model",
    ),
    Var(
        "nominal_inertia_xx_kg_m2", P, start=_ee.inertia_xx_kg_m2, unit="kg.m2", min=1e-6, max=100.0
    ),
    Var(
        "nominal_inertia_yy_kg_m2", P, start=_ee.inertia_yy_kg_m2, unit="kg.m2", min=1e-6, max=100.0
    ),
    Var(
        "nominal_inertia_zz_kg_m2", P, start=_ee.inertia_zz_kg_m2, unit="kg.m2", min=1e-6, max=100.0
    ),
    Var(
        "nominal_motor_inertia_kg_m2",
        P,
        start=_drive.motor_inertia_kg_m2,
        unit="kg.m2",
        min=1e-8,
        max=1.0,
    ),
    Var(
        "nominal_motor_damping_N_m_s_per_rad",
        P,
        start=_drive.motor_damping_N_m_s_per_rad,
        unit="N.m.s/rad",
        min=0.0,
        max=10.0,
    ),
    Var("nominal_screw_lead_m", P, start=_drive.screw_lead_m, unit="m", min=1e-4, max=0.1),
    Var(
        "nominal_gravity_m_per_s2",
        P,
        start=_params.environment.gravity_m_per_s2,
        unit="m/s2",
        min=0.0,
        max=100.0,
    ),
]
INPUTS = [
    *axes("Xd", I, POSE_UNITS, "desired pose", [0.0, 0.0, -0.582, 0.0, 0.0, 0.0]),
    *axes("dXd", I, RATE_UNITS, "desired pose rate", [0.0] * 6),
    *axes("ddXd", I, ACCEL_UNITS, "desired pose acceleration", [0.0] * 6),
    *axes("X", I, POSE_UNITS, "measured pose", [0.0, 0.0, -0.582, 0.0, 0.0, 0.0]),
    *axes("dX", I, RATE_UNITS, "measured pose rate", [0.0] * 6),
    *vector(
        "dtheta", N_WIRES, I, 0.0, "rad/s", "measured motor speed (for the motor-speed damping)"
    ),
]
OUTPUTS = [
    *vector("tau", N_WIRES, O, None, "N.m", "motor torque command (held over the step)"),
    *vector("T_cmd", N_WIRES, O, None, "N", "tensions the torques imply"),
    *axes("z_hat", O, ZETA_UNITS, "RBF compensation"),
    *axes(
        "zeta",
        O,
        ZETA_UNITS,
        "uncertainty of the step that ended now (eq. 7; zero before the first step)",
    ),
    *axes("e", O, POSE_UNITS, "pose error X - Xd"),
    Var("weight_norm", O, description="Frobenius norm of the RBF weights"),
    Var(
        "tension_margin_N",
        O,
        unit="N",
        description="margin of the commanded tensions to their bounds (negative: infeasible)",
    ),
    Var("saturated", O, VarType.boolean, description="a torque was clipped at the limit this step"),
    Var(
        "tensions_feasible",
        O,
        VarType.boolean,
        description="bounded tensions exist for this step's wrench",
    ),
]
VARIABLES = PARAMETERS + INPUTS + OUTPUTS
