"""Controller + plant stepped together directly through the core, with no FMI in between.

The reference the co-simulation must reproduce (and the baseline of its speed benchmark).
Each step of length h: sample the trajectory and the measured state at t, compute the torques
(wdpr.controller.control_step), hold them over [t, t + h] on the plant. The disturbance, if
given, is evaluated from the same sample and held too. The kernels are called through their
compiled entry points, as the FMUs call them, and the measured state is the plant's own output
array, so that the loop costs what the physics costs plus one Python step.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from wdpr.controller import ControllerGains, control_step
from wdpr.jit import specialized
from wdpr.model import PlantModel
from wdpr.plant import Plant
from wdpr.trajectories import SineTrajectory
from wdpr.uncertainty import new_memory


@dataclass
class ClosedLoopLog:
    t_s: np.ndarray
    X: np.ndarray  # (n, 6) pose at the start of each step
    Xd: np.ndarray  # (n, 6)
    tau: np.ndarray  # (n, m)
    T: np.ndarray  # (n, m) plant tensions at the end of each step
    z_hat: np.ndarray  # (n, 6) compensation applied over each step
    zeta: np.ndarray  # (n, 6) uncertainty measured over each step (row k: the step from t_k)
    weight_norm: np.ndarray  # (n,)
    saturated: np.ndarray  # (n,) bool


def run_closed_loop(
    plant: Plant,
    gains: ControllerGains,
    nominal: PlantModel,
    trajectory: SineTrajectory,
    dt_s: float,
    duration_s: float,
    disturbance: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
) -> ClosedLoopLog:
    n = int(round(duration_s / dt_s))
    m = plant.n_wires
    xi, memory = np.zeros((5, 6)), new_memory()
    tau, T_cmd, z_hat, e, zeta = np.zeros(m), np.zeros(m), np.zeros(6), np.zeros(6), np.zeros(6)
    log = ClosedLoopLog(
        np.arange(n) * dt_s,
        np.zeros((n, 6)),
        np.zeros((n, 6)),
        np.zeros((n, m)),
        np.zeros((n, m)),
        np.zeros((n, 6)),
        np.full((n, 6), np.nan),
        np.zeros(n),
        np.zeros(n, dtype=bool),
    )
    w_ext = np.zeros(6)
    reference = np.zeros(18)
    Xd, dXd, ddXd = reference[:6], reference[6:12], reference[12:]
    out = np.zeros(12 + 4 * m)  # the plant's outputs (Plant.write_outputs), updated by every step
    plant.write_outputs(out)
    X, dX, dtheta = out[:6], out[6:12], out[12 + m : 12 + 2 * m]
    control = specialized(
        control_step,
        Xd,
        dXd,
        ddXd,
        X,
        dX,
        dtheta,
        xi,
        memory,
        gains,
        nominal,
        dt_s,
        tau,
        T_cmd,
        z_hat,
        e,
        zeta,
    )
    plant.bind_outputs(out)
    sample = trajectory.sampler(reference)
    for k in range(n):
        t = k * dt_s
        sample(t)
        log.X[k] = X
        saturated, _, _, weight_norm, _ = control(
            Xd,
            dXd,
            ddXd,
            X,
            dX,
            dtheta,
            xi,
            memory,
            gains,
            nominal,
            dt_s,
            tau,
            T_cmd,
            z_hat,
            e,
            zeta,
        )
        if k > 0:
            log.zeta[k - 1] = zeta
        if disturbance is not None:
            w_ext = disturbance(X - Xd, dX - dXd)
        plant.step_and_write(dt_s, tau, w_ext, out)
        log.Xd[k], log.tau[k], log.T[k] = Xd, tau, plant.tension_N
        log.z_hat[k], log.weight_norm[k], log.saturated[k] = z_hat, weight_norm, saturated
    return log
