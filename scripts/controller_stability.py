"""Which communication steps (and gain scales) keep the eq. (33) loop stable, for each wire model?

    python scripts/controller_stability.py

For each case: the plant starts at rest in static equilibrium 2 mm off the held nominal pose,
the `pd` law (bounded tensions) runs for 2 s. "converged": final pose error below 1 um;
"bounded": below the initial 2 mm (slow gains); "DIVERGED": larger, or not finite. Gains
scaled by s mean Kd -> s Kd, Kp -> s^2 Kp (poles scaled by s).
"""

from __future__ import annotations

import numpy as np

from wdpr.closed_loop import run_closed_loop
from wdpr.controller import make_gains, max_stable_step_s
from wdpr.controller_options import PAPER_KD, PAPER_KP
from wdpr.equilibrium import static_equilibrium
from wdpr.geometry import load_geometry
from wdpr.model import build_model
from wdpr.params import load_physical_params
from wdpr.plant import Plant
from wdpr.trajectories import NOMINAL_POSE, SineTrajectory

HOLD = SineTrajectory("hold", NOMINAL_POSE.copy(), np.zeros(6))


def final_error(model, params, rigid, scale, step_s, kv=0.0):
    eq = static_equilibrium(model, NOMINAL_POSE, rigid, 5.0, 500.0)
    substep = params.integration.rigid_substep_s if rigid else params.integration.elastic_substep_s
    plant = Plant(model, eq.y0, eq.rest0_m, rigid, substep)
    plant.y[0] += 2e-3
    gains = make_gains(
        PAPER_KP * scale**2,
        PAPER_KD * scale,
        50.0,
        2e-3,
        2e-2,
        np.full(5, 0.05),
        20.0,
        0.0,
        100.0,
        "pd",
        "bounded",
        5.0,
        500.0,
        motor_damping_N_m_s_per_rad=kv,
    )
    log = run_closed_loop(plant, gains, model, HOLD, step_s, 2.0)  # a state that blew up is NaN
    err = float(np.max(np.abs(log.X[-1] - NOMINAL_POSE)))
    return err if np.isfinite(err) else np.inf


def main() -> None:
    params = load_physical_params()
    model = build_model(load_geometry("feasible"), params)
    print(
        f"sampled double-integrator bound for eq. (33): h_max = {max_stable_step_s(PAPER_KP, PAPER_KD) * 1e3:.3f} ms"
    )
    steps = [2e-4, 5e-4, 9e-4, 9.5e-4, 1e-3]
    print("wire model  gain scale  " + "  ".join(f"{h * 1e3:6.2f} ms " for h in steps))
    for rigid in (True, False):
        for scale in (1.0,) if rigid else (1.0, 0.3, 0.1, 0.03, 0.01):
            errs = [final_error(model, params, rigid, scale, h) for h in steps]
            cells = "  ".join(
                ("converged" if e < 1e-6 else "  bounded" if e < 2e-3 else " DIVERGED")
                for e in errs
            )
            print(f"{'rigid' if rigid else 'elastic':<11} {scale:>10}  {cells}")
    for kv in (0.05, 0.1):
        errs = [final_error(model, params, False, 1.0, h, kv) for h in steps]
        cells = "  ".join(
            ("converged" if e < 1e-6 else "  bounded" if e < 2e-3 else " DIVERGED") for e in errs
        )
        print(f"elastic, motor damping Kv = {kv} N.m.s/rad, gain scale 1.0: {cells}")


if __name__ == "__main__":
    main()
