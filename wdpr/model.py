"""The numbers the kernels need, gathered from a Geometry and PhysicalParams.

``PlantModel`` is a NamedTuple of arrays and floats so that numba compiles functions taking it;
build it with :func:`build_model`. The same structure serves the true plant and the controller's
nominal model (built from the controller's own, possibly wrong, parameters).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from wdpr.geometry import Geometry
from wdpr.params import PhysicalParams


class PlantModel(NamedTuple):
    frame_points_m: np.ndarray  # (m, 3) B_i, world axes
    platform_points_m: np.ndarray  # (m, 3) P_i, body axes
    mass_kg: float
    inertia_diag_kg_m2: np.ndarray  # (3,) principal inertia about the centre of mass, body axes
    motor_inertia_kg_m2: np.ndarray  # (m,) M0
    motor_damping_N_m_s_per_rad: np.ndarray  # (m,) D0
    mu_m_per_rad: float  # ball-screw lead / 2 pi
    wire_EA_N: float
    wire_damping_N_s_per_m: float
    gravity_m_per_s2: float


def build_model(geometry: Geometry, params: PhysicalParams) -> PlantModel:
    m = geometry.n_wires
    ee, drive = params.end_effector, params.drive
    return PlantModel(
        frame_points_m=np.ascontiguousarray(geometry.frame_points_m, dtype=np.float64),
        platform_points_m=np.ascontiguousarray(geometry.platform_points_m, dtype=np.float64),
        mass_kg=ee.mass_kg,
        inertia_diag_kg_m2=np.array(
            [ee.inertia_xx_kg_m2, ee.inertia_yy_kg_m2, ee.inertia_zz_kg_m2], dtype=np.float64
        ),
        motor_inertia_kg_m2=np.full(m, drive.motor_inertia_kg_m2),
        motor_damping_N_m_s_per_rad=np.full(m, drive.motor_damping_N_m_s_per_rad),
        mu_m_per_rad=params.screw_mu_m_per_rad,
        wire_EA_N=params.wire.axial_stiffness_EA_N,
        wire_damping_N_s_per_m=params.wire.damping_N_s_per_m,
        gravity_m_per_s2=params.environment.gravity_m_per_s2,
    )
