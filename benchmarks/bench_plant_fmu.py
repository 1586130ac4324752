"""Cost of one 1 ms doStep of the elastic plant FMU, inputs set and outputs read, through FMPy.

    python benchmarks/bench_plant_fmu.py [--repeats 7] [--steps 2000] [--fmu dist/WDPRPlant.fmu]

"raw" passes preallocated ctypes arrays of value references and values straight to
fmi2SetReal / fmi2DoStep / fmi2GetReal (what the orchestrator does); "FMPy API" uses
FMU2Slave.setReal/getReal with Python lists, for comparison. Target (issue 3): raw <= 40 us.
"""

from __future__ import annotations

import argparse
import ctypes
from pathlib import Path

from fmu_runtime.build_all import build_all
from timing import open_initialized_fmu, repeat_medians_us, summary

REPO = Path(__file__).resolve().parents[1]
STEP_S = 1e-3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--fmu", type=Path, default=None, help="default: build into dist/ first")
    args = parser.parse_args()
    path = args.fmu or next(p for p in build_all(REPO / "dist") if p.stem == "WDPRPlant")
    fmu, md, vr = open_initialized_fmu(path)
    in_names = [f"tau[{i}]" for i in range(1, 9)] + [f"w_ext[{i}]" for i in range(1, 7)]
    out_names = [v.name for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    hold = fmu.getReal([vr[f"tau_hold[{i}]"] for i in range(1, 9)])
    in_vr = (ctypes.c_uint * len(in_names))(*[vr[n] for n in in_names])
    out_vr = (ctypes.c_uint * len(out_names))(*[vr[n] for n in out_names])
    in_val = (ctypes.c_double * len(in_names))(*(hold + [0.0] * 6))
    out_val = (ctypes.c_double * len(out_names))()
    dll, c = fmu.dll, fmu.component
    state = {"t": 0.0}

    def raw_step():
        dll.fmi2SetReal(c, in_vr, len(in_names), in_val)
        dll.fmi2DoStep(c, state["t"], STEP_S, 1)
        dll.fmi2GetReal(c, out_vr, len(out_names), out_val)
        state["t"] += STEP_S

    in_list, out_list = list(in_vr), list(out_vr)
    in_values = list(in_val)

    def api_step():
        fmu.setReal(in_list, in_values)
        fmu.doStep(state["t"], STEP_S)
        fmu.getReal(out_list)
        state["t"] += STEP_S

    def raw_io_only():
        dll.fmi2SetReal(c, in_vr, len(in_names), in_val)
        dll.fmi2GetReal(c, out_vr, len(out_names), out_val)

    print(f"plant FMU: {len(in_names)} inputs set, {len(out_names)} outputs read per step, elastic wires, "
          f"{args.repeats} repeats of {args.steps} steps")
    for name, fn in (("raw ctypes, preallocated", raw_step), ("FMPy API", api_step), ("raw set + get only", raw_io_only)):
        print(summary(name, repeat_medians_us(fn, args.repeats, args.steps), width=28))
    fmu.terminate()
    fmu.freeInstance()


if __name__ == "__main__":
    main()
