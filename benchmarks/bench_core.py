"""Cost of the compiled plant core: one 1 ms window of the elastic model, and one right-hand side.

    python benchmarks/bench_core.py [--repeats 7] [--windows 2000]

Prints medians over repeats (each repeat times many calls and takes their median), so that the
noise of a shared 2-core machine shows up as spread between repeats, not in the figure.
Target (issue 2): elastic window <= 20 us.
"""

from __future__ import annotations

import argparse

import numpy as np
from timing import repeat_medians_us, summary

from wdpr.dynamics_elastic import elastic_rhs
from wdpr.equilibrium import static_equilibrium
from wdpr.geometry import load_geometry
from wdpr.integrate import integrate_window
from wdpr.model import build_model
from wdpr.params import load_physical_params
from wdpr.trajectories import NOMINAL_POSE

WINDOW_S = 1e-3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--windows", type=int, default=2000)
    args = parser.parse_args()
    params = load_physical_params()
    model = build_model(load_geometry("feasible"), params)
    h = params.integration.elastic_substep_s
    eq_e = static_equilibrium(model, NOMINAL_POSE, False, 5.0, 500.0)
    eq_r = static_equilibrium(model, NOMINAL_POSE, True, 5.0, 500.0)
    y_e, y_r = eq_e.y0.copy(), eq_r.y0.copy()
    y_e[6:12] = y_r[6:12] = [0.01, 0.0, 0.0, 0.05, 0.0, 0.0]
    T = np.zeros(8)
    w = np.zeros(6)
    dy, f, R = np.zeros_like(y_e), np.zeros(6), np.zeros((3, 3))
    rhs_batch = 1000

    from numba import njit

    @njit
    def many_rhs(n, y, tau, w_ext, mdl, rest0, dy, T, f, R):
        for _ in range(n):
            elastic_rhs(y, tau, w_ext, mdl, rest0, dy, T, f, R)

    cases = {
        "elastic window (1 ms)": lambda: integrate_window(
            y_e, eq_e.tau0_N_m, w, model, eq_e.rest0_m, False, WINDOW_S, h, T
        ),
        "rigid window (1 ms, one RK4 step)": lambda: integrate_window(
            y_r, eq_r.tau0_N_m, w, model, eq_r.rest0_m, True, WINDOW_S, WINDOW_S, T
        ),
        "elastic right-hand side": lambda: many_rhs(
            rhs_batch, y_e, eq_e.tau0_N_m, w, model, eq_e.rest0_m, dy, T, f, R
        ),
    }
    print(
        f"elastic sub-step {h * 1e6:.0f} us -> {int(np.ceil(WINDOW_S / h))} RK4 steps, "
        f"{4 * int(np.ceil(WINDOW_S / h)) + 1} right-hand sides per window; {args.repeats} repeats"
    )
    for name, fn in cases.items():
        per_repeat = repeat_medians_us(fn, args.repeats, args.windows if "window" in name else 200)
        if "right-hand" in name:
            per_repeat = [v / rhs_batch for v in per_repeat]
        print(summary(name, per_repeat, digits=3))


if __name__ == "__main__":
    main()
