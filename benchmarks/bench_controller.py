"""Cost of one control step: in-process (wdpr.controller.control_step) and as an FMU doStep.

    python benchmarks/bench_controller.py [--repeats 7] [--steps 2000]

The FMU figure includes setting its 30 inputs and reading its 28 Real outputs through FMPy
with preallocated ctypes arrays. "entry point" is the call as the FMU makes it, without numba's
type dispatch (wdpr.jit.specialized), which costs about 3 us for the NamedTuple arguments. Also
timed: the worst case of bounded tensions, when no feasible tensions exist and the max-margin
LP runs. Targets (issue 4): in-process <= 30 us, FMU <= 50 us.
"""

from __future__ import annotations

import argparse
import ctypes
from pathlib import Path

import numpy as np
from timing import open_initialized_fmu, repeat_medians_us, summary

from fmu_runtime.build_all import build_all
from wdpr.controller import control_step, make_gains
from wdpr.controller_options import PAPER_KD, PAPER_KP
from wdpr.geometry import load_geometry
from wdpr.jit import specialized
from wdpr.model import build_model
from wdpr.params import load_physical_params
from wdpr.trajectories import paper_6dof
from wdpr.uncertainty import new_memory

REPO = Path(__file__).resolve().parents[1]
STEP_S = 5e-4


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--steps", type=int, default=2000)
    args = parser.parse_args()
    model = build_model(load_geometry("feasible"), load_physical_params())
    Xd, dXd, ddXd = paper_6dof().evaluate(1.0)
    X, dX = Xd + 1e-3, dXd + 1e-3
    xi, memory, zeta = np.zeros((5, 6)), new_memory(), np.zeros(6)
    tau, T, z, e, dtheta = np.zeros(8), np.zeros(8), np.zeros(6), np.zeros(6), np.zeros(8)
    print(f"{args.repeats} repeats of {args.steps} steps, medians")
    for handling in ("pseudo_inverse", "bounded"):
        gains = make_gains(
            PAPER_KP,
            PAPER_KD,
            50.0,
            2e-3,
            2e-2,
            np.full(5, 0.05),
            20.0,
            0.0,
            0.64,
            "rbf_pd",
            handling,
            5.0,
            500.0,
        )
        direct = specialized(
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
            model,
            STEP_S,
            tau,
            T,
            z,
            e,
            zeta,
        )
        for how, fn in (("", control_step), (" (entry point)", direct)):

            def step(fn=fn, gains=gains):
                xi[:] = 0.0  # fixed inputs would otherwise make the weights grow without bound
                fn(
                    Xd,
                    dXd,
                    ddXd,
                    X,
                    dX,
                    dtheta,
                    xi,
                    memory,
                    gains,
                    model,
                    STEP_S,
                    tau,
                    T,
                    z,
                    e,
                    zeta,
                )

            print(
                summary(
                    f"in-process control step, {handling}{how}",
                    repeat_medians_us(step, args.repeats, args.steps),
                    width=52,
                )
            )

    gains = make_gains(
        PAPER_KP,
        PAPER_KD,
        50.0,
        2e-3,
        2e-2,
        np.full(5, 0.05),
        20.0,
        0.0,
        0.64,
        "rbf_pd",
        "bounded",
        200.0,
        201.0,
    )
    m = repeat_medians_us(
        lambda: control_step(
            Xd, dXd, ddXd, X, dX, dtheta, xi, memory, gains, model, STEP_S, tau, T, z, e, zeta
        ),
        args.repeats,
        args.steps,
    )
    print(summary("in-process, bounded, infeasible", m, width=52))

    path = next(p for p in build_all(REPO / "dist") if p.stem == "RBFAdaptivePD")
    # gamma = 0: the same work per step, but fixed inputs cannot grow the weights
    fmu, md, vr = open_initialized_fmu(path, {"gamma": 0.0})
    ins = [f"{g}[{i}]" for g in ("Xd", "dXd", "ddXd", "X", "dX") for i in range(1, 7)]
    outs = [v.name for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    in_vr = (ctypes.c_uint * len(ins))(*[vr[n] for n in ins])
    out_vr = (ctypes.c_uint * len(outs))(*[vr[n] for n in outs])
    in_val = (ctypes.c_double * len(ins))(*np.concatenate([Xd, dXd, ddXd, X, dX]))
    out_val = (ctypes.c_double * len(outs))()
    dll, c = fmu.dll, fmu.component
    clock = {"t": 0.0}

    def fmu_step():
        dll.fmi2SetReal(c, in_vr, len(ins), in_val)
        dll.fmi2DoStep(c, clock["t"], STEP_S, 1)
        dll.fmi2GetReal(c, out_vr, len(outs), out_val)
        clock["t"] += STEP_S

    print(
        summary(
            "FMU doStep + I/O (bounded, raw ctypes)",
            repeat_medians_us(fmu_step, args.repeats, args.steps),
            width=52,
        )
    )
    fmu.terminate()
    fmu.freeInstance()


if __name__ == "__main__":
    main()
