"""Speed of whole co-simulations: real-time factor, start-up, and the cost of the co-simulation
against the same physics stepped directly through the core.

    python benchmarks/bench_cosim.py [--repeats 3] [--seconds 10]

For each scenario:
- "co-simulation" is `orchestrator.cosim.run.run_scenario` (FMUs through FMPy, MCAP logging of every
  step by the log writer process beside the master, the wait for it to finish included);
- "log in zstd" the same with the log's chunks in zstd (the default for protobuf messages is lz4:
  files 5 % larger, written and read back faster);
- "log at 1 kHz" the same with the scenario's log_every set so that every 1 ms is logged;
- "no log" the same master loop without the logger (its loop in C, orchestrator/cosim/master_loop.c),
  and the same with the loop in Python (WDPR_COSIM_PYTHON_MASTER=1);
- "no log, its SSP export" the same scenario exported (`wdpr-cosim export-ssp`) and loaded back:
  four FMUs, the trajectory and the disturbance FMUs stepping through their compiled doStep
  instead of the master's own blocks;
- "no log, beside a busy core" the same while another process spins on the other core: what
  this machine takes from a loop when both of its cores are busy, as they are in a logged run
  (on the shared 2-core VM of 2026-12-14: 0-25 %, depending on the hour);
- "direct core" is `wdpr.closed_loop.run_closed_loop` with the same plant, controller and
  disturbance in one Python loop (the issue's baseline of the ratio);
- "compiled core loop" the same physics in one numba loop with no Python per step: the floor,
  which shows what the Python around the kernels costs;
- "log writer alone" is the writer process's code fed a run's rows from memory (is the log or
  the master the slower side?), its kernels loaded first as a writer process loads them before
  its run, the median of WRITER_PASSES passes.
Start-up = instantiating and initialising the FMUs with their compiled kernels cached (warm),
and with the log also the writer's start, which overlaps it. The first run in a process (as a
`wdpr-cosim run` is) also loads the FMUs' code and kernels into it: its line is printed apart. Both scenarios run
as shipped (paper-6dof with eq. 34 literally, paper-6dof-honest with the moments at 0.1); the direct loops
(benchmarks/core_loops.py) copy their controllers. The runs take turns within each repeat, and a ratio
is the median of the repeats' ratios: the machine's noise changes over minutes, and a ratio of
runs minutes apart measures that too.
Targets (issue 5): >= 30x real time, ratio <= 2, warm start-up <= 3 s.
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import dataclasses
import io
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from core_loops import SCENARIOS, compiled_core, direct_core

from orchestrator.cosim.master import Master
from orchestrator.cosim.master_loop import DISABLE as MASTER_LOOP_ENV
from orchestrator.cosim.run import make_components, run_scenario
from orchestrator.cosim.scenario import check_wiring, load_scenario
from orchestrator.log.mcap_writer import DEFAULT_COMPRESSIONS
from orchestrator.log.recorder import load_kernels
from orchestrator.log.writer_process import ROWS_PER_BLOCK, LogProcess, encode_frame, serve
from orchestrator.ssp.export import export_ssp
from orchestrator.ssp.load import load_ssp
from wdpr.params import load_physical_params


def scenario_for(name: str, seconds: float, log_every: int = 1):
    s = load_scenario(name)
    return dataclasses.replace(s, stop_time_s=seconds, log_every=log_every)


def master_only(scenario, loop: str = "compiled") -> tuple[float, float]:
    """(start-up, stepping) seconds of the master without a log, its loop in C ("compiled", when
    the library is there) or in Python ("python")."""
    with _master_loop(loop):
        return _master_only(scenario, loop)


@contextlib.contextmanager
def _master_loop(loop: str):
    before = os.environ.get(MASTER_LOOP_ENV)
    os.environ[MASTER_LOOP_ENV] = "1" if loop == "python" else "0"
    try:
        yield
    finally:
        if before is None:
            del os.environ[MASTER_LOOP_ENV]
        else:
            os.environ[MASTER_LOOP_ENV] = before


def _master_only(scenario, loop: str) -> tuple[float, float]:
    start = time.perf_counter()
    comps = make_components(scenario, None, None)
    master = Master(
        scenario,
        comps,
        check_wiring(scenario, {n: (c.inputs, c.outputs) for n, c in comps.items()}),
    )
    master.initialize(0.0)
    startup = time.perf_counter() - start
    t0 = time.perf_counter()
    master.run()
    wall = time.perf_counter() - t0
    master.terminate()
    if master.loop_kind != loop:
        raise SystemExit(f"the master's loop ran in {master.loop_kind}, not {loop}")
    return startup, wall


def master_beside_busy_core(scenario) -> float:
    """Seconds of the no-log master loop while a second process spins (keeping the other core busy)."""
    spinner = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        time.sleep(0.2)
        return master_only(scenario)[1]
    finally:
        spinner.kill()
        spinner.wait()


def run_rows(scenario, steps: int) -> tuple[LogProcess, np.ndarray]:
    """The rows the master hands the log writer in the first ``steps`` steps of a run."""
    comps = make_components(scenario, None, None)
    master = Master(
        scenario,
        comps,
        check_wiring(scenario, {n: (c.inputs, c.outputs) for n, c in comps.items()}),
    )
    # not entered: its row layout only
    log = LogProcess(Path("unused.mcap"), {}, {}, comps, scenario.step_s, 1)
    rows = np.zeros((steps, log.width))
    master.initialize(0.0)
    h = scenario.step_s
    for k in range(steps):
        master.step(k * h, h)
        log.fill_row(rows[k], k, k * h)
    master.terminate()
    return log, rows


WRITER_PASSES = 7  # passes of the writer alone (each 0.1-0.4 s)


def writer_only(log: LogProcess, rows: np.ndarray) -> float:
    """Seconds the log writer alone needs for these rows (fed from memory, no master), its
    modules and kernels loaded first, as a writer process loads them before its run's first
    frame (orchestrator.log.writer_process); without that, the first repeat timed their load."""
    load_kernels()
    with tempfile.TemporaryDirectory() as tmp:
        opening = ("open", str(Path(tmp) / "w.mcap"), *log.opening[2:])
        frames = [opening] + [
            ("rows", rows[i : i + ROWS_PER_BLOCK].tobytes())
            for i in range(0, len(rows), ROWS_PER_BLOCK)
        ]
        data = b"".join(encode_frame(m) for m in [*frames, ("close",)])
        with contextlib.redirect_stdout(io.StringIO()):  # the writer's "ready" line
            start = time.perf_counter()
            serve(io.BytesIO(data))
            return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--seconds", type=float, default=10.0)
    args = parser.parse_args()
    for name in SCENARIOS:
        scenario = scenario_for(name, args.seconds)
        steps = int(round(scenario.stop_time_s / scenario.step_s))
        every_ms = max(1, int(round(1e-3 / scenario.step_s)))  # the log at 1 kHz
        sparse = scenario_for(name, args.seconds, every_ms)
        zstd = dataclasses.replace(scenario, log_compression="zstd")
        loop, loop_zstd, loop_1k, bare, busy, core, floor = [], [], [], [], [], [], []
        bare_python, bare_ssp = [], []
        with tempfile.TemporaryDirectory() as tmp:
            package = load_ssp(export_ssp(scenario, None, Path(tmp) / "scenario.ssp"))
            master_only(package)  # its FMUs' kernels loaded
            # loads the caches into this process
            # interleaved, so each repeat's ratio compares the same minutes of a noisy machine
            first = run_scenario(scenario, Path(tmp) / "warm.mcap")
            for i in range(args.repeats):
                r = run_scenario(scenario, Path(tmp) / f"r{i}.mcap")
                loop.append((r.wall_s - r.startup_s, r.startup_s))
                r = run_scenario(zstd, Path(tmp) / f"z{i}.mcap")
                loop_zstd.append(r.wall_s - r.startup_s)
                r = run_scenario(sparse, Path(tmp) / f"s{i}.mcap")
                loop_1k.append(r.wall_s - r.startup_s)
                bare.append(master_only(scenario))
                bare_python.append(master_only(scenario, "python")[1])
                bare_ssp.append(master_only(package)[1])
                busy.append(master_beside_busy_core(scenario))
                core.append(direct_core(name, scenario))
                floor.append(compiled_core(name, scenario))
        ratio_log = [row[0] / c for row, c in zip(loop, core, strict=True)]
        ratio_1k = [t / c for t, c in zip(loop_1k, core, strict=True)]
        ratio_zstd = [t / c for t, c in zip(loop_zstd, core, strict=True)]
        ratio_bare = [b[1] / c for b, c in zip(bare, core, strict=True)]
        log, rows = run_rows(scenario, min(steps, 20000))
        # a pass is 0.1 s: more of them than of the runs, for a median that one busy moment of
        # this shared machine does not move
        passes = max(args.repeats, WRITER_PASSES)
        writer = np.median([writer_only(log, rows) for _ in range(passes)]) / len(rows)
        json_log = copy.copy(log)
        json_log.opening = (*log.opening[:-2], DEFAULT_COMPRESSIONS["json"], "json")
        writer_json = np.median([writer_only(json_log, rows) for _ in range(passes)]) / len(rows)
        m_loop, m_bare, m_core = (
            np.median([row[0] for row in loop]),
            np.median([b[1] for b in bare]),
            np.median(core),
        )
        print(
            f"{name}: {scenario.stop_time_s:g} s at {scenario.step_s * 1e3:g} ms ({steps} "
            f"steps), medians of {args.repeats}"
        )
        print(
            f"  co-simulation with MCAP log : {m_loop:7.2f} s  real-time factor {scenario.stop_time_s / m_loop:6.2f}  "
            f"{1e6 * m_loop / steps:6.1f} us/step  start-up {np.median([row[1] for row in loop]):.2f} s"
        )
        first_loop = first.wall_s - first.startup_s
        print(
            f"  the same, first in a process: {first_loop:7.2f} s  real-time factor "
            f"{scenario.stop_time_s / first_loop:6.2f}  "
            f"{1e6 * first_loop / steps:6.1f} us/step  start-up {first.startup_s:.2f} s  (as `wdpr-cosim run` starts)"
        )
        m_zstd = np.median(loop_zstd)
        print(
            f"  co-simulation, log in zstd  : {m_zstd:7.2f} s  real-time factor {scenario.stop_time_s / m_zstd:6.2f}  "
            f'{1e6 * m_zstd / steps:6.1f} us/step  (log_compression = "zstd")'
        )
        m_1k = np.median(loop_1k)
        print(
            f"  co-simulation, log at 1 kHz : {m_1k:7.2f} s  real-time factor {scenario.stop_time_s / m_1k:6.2f}  "
            f"{1e6 * m_1k / steps:6.1f} us/step  (log_every = {every_ms})"
        )
        print(
            f"  co-simulation, no log       : {m_bare:7.2f} s  real-time factor {scenario.stop_time_s / m_bare:6.2f}  "
            f"{1e6 * m_bare / steps:6.1f} us/step  start-up {np.median([b[0] for b in bare]):.2f} s"
        )
        m_python = np.median(bare_python)
        print(
            f"  no log, master loop in Python: {m_python:6.2f} s  real-time factor "
            f"{scenario.stop_time_s / m_python:6.2f}  {1e6 * m_python / steps:6.1f} us/step  "
            f"(WDPR_COSIM_PYTHON_MASTER=1; the line above: the loop in C)"
        )
        m_ssp = np.median(bare_ssp)
        print(
            f"  no log, its SSP export      : {m_ssp:7.2f} s  real-time factor {scenario.stop_time_s / m_ssp:6.2f}  "
            f"{1e6 * m_ssp / steps:6.1f} us/step  (four FMUs; {m_ssp / m_bare:.2f} x the scenario's time)"
        )
        m_busy = np.median(busy)
        print(
            f"  no log, beside a busy core  : {m_busy:7.2f} s  real-time factor {scenario.stop_time_s / m_busy:6.2f}  "
            f"{1e6 * m_busy / steps:6.1f} us/step  (another process spinning on the other core)"
        )
        print(
            f"  direct core loop            : {m_core:7.2f} s  real-time factor {scenario.stop_time_s / m_core:6.2f}  "
            f"{1e6 * m_core / steps:6.1f} us/step"
        )
        m_floor = np.median(floor)
        print(
            f"  compiled core loop          : {m_floor:7.2f} s  real-time factor "
            f"{scenario.stop_time_s / m_floor:6.2f}  "
            f"{1e6 * m_floor / steps:6.1f} us/step  (the same physics with no Python in the loop: the floor)"
        )
        print(
            f"  log writer process alone    : {1e6 * writer:6.1f} us/row (7 messages a row, protobuf; "
            f"a run's first {len(rows)} rows, median of {passes} passes; target <= 5)"
        )
        print(
            f"  the same, log in JSON       : {1e6 * writer_json:6.1f} us/row "
            '(log_encoding = "json")'
        )
        print(
            f"  ratio co-simulation / core  : {np.median(ratio_log):.2f} with log, "
            f"{np.median(ratio_zstd):.2f} with it in zstd, "
            f"{np.median(ratio_1k):.2f} with the log at 1 kHz, {np.median(ratio_bare):.2f} "
            "without (medians of the repeats' ratios; with log "
            f"{min(ratio_log):.2f} .. {max(ratio_log):.2f})"
        )
        floor_ratios = [
            np.median([a / f for a, f in zip(x, floor, strict=True)])
            for x in ([row[0] for row in loop], [b[1] for b in bare], core, bare_python)
        ]
        print(
            f"  ratio to the compiled loop  : {floor_ratios[0]:.2f} with log, {floor_ratios[1]:.2f} without, "
            f"{floor_ratios[2]:.2f} for the direct core loop (times)"
        )
        print(
            f"  speed of the compiled loop's: {1 / floor_ratios[0]:.2f}x with log (target >= 0.7), "
            f"{1 / floor_ratios[1]:.2f}x without (target >= 0.85); "
            f"{1 / floor_ratios[3]:.2f}x without, the master loop in Python"
        )
        # one RK4 step per window of up to 1 ms: a 1 ms step would cost what this one does
        if SCENARIOS[name]["rigid"]:
            print(
                f"  at 1 kHz (the issue's rate) the steps would cost about the same and the real-time factors be "
                f"{1e-3 / scenario.step_s:g} times higher, but eq. (33)'s gains are unstable above a 0.952 ms step"
            )
        else:
            h_max = 2.0 * load_physical_params().drive.motor_inertia_kg_m2 / SCENARIOS[name]["kv"]
            print(
                "  not at 1 kHz (the issue's rate): the motor-speed damping needs Kv h / M0 < "
                f"2, h < {h_max * 1e3:.2f} ms; "
                f"the scenario runs at {scenario.step_s * 1e3:g} ms"
            )


if __name__ == "__main__":
    main()
