"""Cost of one 1 ms doStep of the elastic plant FMU, inputs set and outputs read, through FMPy.

    python benchmarks/bench_plant_fmu.py [--repeats 7] [--steps 2000] [--fmu dist/WDPRPlant.fmu]

"raw" passes preallocated ctypes arrays of value references and values straight to
fmi2SetReal / fmi2DoStep / fmi2GetReal (what the orchestrator does); "FMPy API" uses
FMU2Slave.setReal/getReal with Python lists, for comparison. Target (issue 3): raw <= 40 us.

Then the start of the FMU as an external importer meets it: unpacked into a fresh temporary
folder by FMPy, fmi2Instantiate to fmi2ExitInitializationMode, in a new process, with an empty
compiled-kernel cache the first time and the same cache from another fresh folder the second
and third (the cache is keyed by the sources' content: wdpr.jit). Target (issue 19): the second
<= 3 s.
"""

from __future__ import annotations

import argparse
import ctypes
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from timing import open_initialized_fmu, repeat_medians_us, summary

from fmu_runtime.build_all import build_all

REPO = Path(__file__).resolve().parents[1]
STEP_S = 1e-3


FRESH_START = """
import sys, tempfile, time
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
path = sys.argv[1]
folder = extract(path, tempfile.mkdtemp(prefix="importer-"))
md = read_model_description(path)
start = time.perf_counter()
fmu = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier, instanceName="x")
fmu.instantiate()
fmu.setupExperiment(startTime=0.0)
fmu.enterInitializationMode()
fmu.exitInitializationMode()
print(time.perf_counter() - start)
fmu.terminate()
fmu.freeInstance()
"""


def fresh_folder_starts(path: Path, runs: int = 3) -> list[float]:
    """Seconds from fmi2Instantiate to fmi2ExitInitializationMode, each run in a new process
    from a new unpack folder, all sharing one cache that starts empty."""
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "XDG_CACHE_HOME": cache}
        env.pop("NUMBA_CACHE_DIR", None)
        return [
            float(
                subprocess.run(
                    [sys.executable, "-c", FRESH_START, str(path)],
                    env=env,
                    capture_output=True,
                    text=True,
                    check=True,
                    timeout=600,
                ).stdout.split()[-1]
            )
            for _ in range(runs)
        ]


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

    print(
        f"plant FMU: {len(in_names)} inputs set, {len(out_names)} outputs read per step, elastic wires, "
        f"{args.repeats} repeats of {args.steps} steps"
    )
    for name, fn in (
        ("raw ctypes, preallocated", raw_step),
        ("FMPy API", api_step),
        ("raw set + get only", raw_io_only),
    ):
        print(summary(name, repeat_medians_us(fn, args.repeats, args.steps), width=28))
    fmu.terminate()
    fmu.freeInstance()
    first, *later = fresh_folder_starts(path)
    print(
        f"start from a fresh unpack folder (instantiate to exitInitializationMode): {first:.1f} s with an empty "
        f"kernel cache, then {', '.join(f'{s:.2f}' for s in later)} s from other fresh folders (target <= 3 s)"
    )


if __name__ == "__main__":
    main()
