"""Elastic, unilateral wires: the plant model that lets wires go slack.

State y = [p (3), attitude (3), v (3), omega (3), theta (m), theta' (m)]  (12 + 2m values).

Drive i (motor + ball screw). The motor turns theta_i (rad, positive reels the wire in); the
screw moves the wire by mu per radian, so the unstretched (rest) length of the free wire is

    ell_i = ell0_i - mu theta_i,        ell0_i = rest length at theta_i = 0.

The wire tension resists reeling in, so the motor obeys the paper's eq. (1) as printed,

    M0 theta_i'' + D0 theta_i' + mu T_i = tau_i.

Wire i stretches by s_i = L_i(X) - ell_i at the rate s_i' = L_i' + mu theta_i' and pulls only:

    T_i = max(0, k_i s_i + c s_i')  if s_i > 0,   T_i = 0 otherwise,    k_i = EA / ell_i.

End effector: M6 [v'; omega'] + b6 = S T + w_ext (wdpr.platform), attitude rates H^-1 omega.

Energy. With E = 1/2 m |v|^2 + 1/2 w_b . I_b w_b + sum 1/2 M0 theta'^2 + m g z
+ sum_{s_i > 0} 1/2 k_i s_i^2, the power balance is

    E' = sum tau_i theta_i' - sum D0 theta_i'^2 - sum c s_i'^2 [T_i > 0] + v.f_ext + omega.n_ext
         + sum_{s_i > 0} 1/2 (EA / ell_i^2) s_i^2 mu theta_i',

where the last term is the strain energy carried by wire as it is reeled through the drive (k
depends on the free length). tests/core/test_dynamics_elastic.py checks this balance.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from wdpr.attitude import omega_to_rate, rotation_into, rotation_matrix
from wdpr.jit import kernel
from wdpr.kinematics import wire_geometry, wire_length_rate
from wdpr.platform import platform_acceleration

if TYPE_CHECKING:
    from wdpr.model import PlantModel

# k = EA / ell is capped here; a wire reeled in further is an error upstream
MIN_REST_LENGTH_M = 1e-3


@kernel
def elastic_rhs(
    y: np.ndarray,
    tau: np.ndarray,
    w_ext: np.ndarray,
    model: PlantModel,
    rest0: np.ndarray,
    dy: np.ndarray,
    T: np.ndarray,
    f: np.ndarray,
    R: np.ndarray,
) -> None:
    """Write y' into ``dy`` and wire tensions into ``T`` (m,).

    ``f`` (6,) and ``R`` (3, 3) are scratch buffers, so that the hot loop allocates nothing.
    """
    B = model.frame_points_m
    P = model.platform_points_m
    m = B.shape[0]
    mu = model.mu_m_per_rad
    EA = model.wire_EA_N
    c = model.wire_damping_N_s_per_m
    M0 = model.motor_inertia_kg_m2
    D0 = model.motor_damping_N_m_s_per_rad
    rotation_into(y[3], y[4], y[5], R)
    twist = y[6:12]
    for a in range(6):
        f[a] = w_ext[a]
    for i in range(m):
        rx, ry, rz, ux, uy, uz, L = wire_geometry(B, P, R, y, i)
        dL = wire_length_rate(rx, ry, rz, ux, uy, uz, twist)
        th = y[12 + i]
        dth = y[12 + m + i]
        rest = rest0[i] - mu * th
        s = L - rest
        t = 0.0
        if s > 0.0:
            t = EA / max(rest, MIN_REST_LENGTH_M) * s + c * (dL + mu * dth)
            if t < 0.0:
                t = 0.0
        T[i] = t
        f[0] += t * ux
        f[1] += t * uy
        f[2] += t * uz
        f[3] += t * (ry * uz - rz * uy)
        f[4] += t * (rz * ux - rx * uz)
        f[5] += t * (rx * uy - ry * ux)
        dy[12 + i] = dth
        dy[12 + m + i] = (tau[i] - D0[i] * dth - mu * t) / M0[i]
    dy[0] = twist[0]
    dy[1] = twist[1]
    dy[2] = twist[2]
    omega_to_rate(y[4], y[5], y[9:12], dy[3:6])
    platform_acceleration(R, y[9:12], f, model, dy[6:12])


@kernel
def elastic_energy_J(y: np.ndarray, model: PlantModel, rest0: np.ndarray) -> float:
    """Mechanical energy E of the docstring (kinetic + gravity + wire strain), in joules."""
    B = model.frame_points_m
    P = model.platform_points_m
    m = B.shape[0]
    mu = model.mu_m_per_rad
    R = rotation_matrix(y[3], y[4], y[5])
    wb = R.T @ y[9:12]
    E = 0.5 * model.mass_kg * (y[6] ** 2 + y[7] ** 2 + y[8] ** 2)
    E += 0.5 * np.sum(model.inertia_diag_kg_m2 * wb * wb)
    E += model.mass_kg * model.gravity_m_per_s2 * y[2]
    for i in range(m):
        E += 0.5 * model.motor_inertia_kg_m2[i] * y[12 + m + i] ** 2
        rest = rest0[i] - mu * y[12 + i]
        s = wire_geometry(B, P, R, y, i)[6] - rest
        if s > 0.0:
            E += 0.5 * model.wire_EA_N / rest * s * s
    return E
