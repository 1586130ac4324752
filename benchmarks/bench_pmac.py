"""The simulated Turbo PMAC on loopback: can it serve a 1 kHz control tick in real time?

    python benchmarks/bench_pmac.py [--seconds 10] [--tick-ms 1.0] [--rt-priority N] [--repeats 1]

Real-time mode: `wdpr-cosim pmac-sim --realtime` in its own process, on a core of its own (as
the adapter places it; this client on the other cores); the client sends one
batched torque line and one encoder query per tick (what the adapter sends), paced on the wall
clock (sleep, then spin the last 250 us; with ``--tick-clock spin`` spin throughout:
hw_adapter.clock). Prints the share of missed ticks (a
tick that starts more than one tick late) and in how many stalls they came, tick jitter (start
time minus schedule) p50/p99, what started each stall (replies that took over a tick, or the
client itself), and the command round-trip latency p50/p99. Lock-step
mode: the real-time factor of the same traffic with two servo cycles advanced per tick.
Targets (issue 6): missed <= 0.1 %, jitter p99 <= 200 us.

``--rt-priority N``: the simulator's servo loop at SCHED_FIFO priority N and this client at N - 1,
as the adapter's ``rt_priority`` runs them (needs root or CAP_SYS_NICE, and
``sysctl kernel.sched_rt_runtime_us=-1`` for the spinning servo loop: pmac-sim refuses
otherwise, and says so; see hw_adapter/realtime_priority.py).

First, as a baseline for the real-time figures, how much the machine itself stalls: one process
reading the clock in a loop, nothing else running, for as long as the real-time test. On a
shared VM it loses whole milliseconds, at times 100 ms and more, to the host; a tick loop cannot
miss fewer ticks than the time the machine takes away.
"""

from __future__ import annotations

import argparse
import gc
import os
import socket
import time
from dataclasses import dataclass

import numpy as np
from dls_pmaclib.dls_pmacremote import PmacEthernetInterface

from hw_adapter.adapter import QUERY  # the adapter's own per-tick query
from hw_adapter.clock import TICK_CLOCKS, wait_until
from hw_adapter.realtime_priority import (
    RT_RUNTIME_PATH,
    check_priority,
    restore,
    set_fifo,
    tick_loop_priority,
)
from hw_adapter.servo import GLOBAL_VARIABLE_DEFAULTS, I10_UNITS_PER_MS
from hw_adapter.simulator_process import SimulatorStartError, start_simulator

TORQUES = "".join(f"#{i}O{0.5 * (-1) ** i:.4f}" for i in range(1, 9))


def _start(lockstep: bool, rt_priority: int | None = None):
    """The simulator and a client; in real time placed as the adapter places them (the simulator
    on a core of its own, this process on the others)."""
    simulator = start_simulator(lockstep=lockstep, own_core=not lockstep, rt_priority=rt_priority)
    pmac = PmacEthernetInterface(timeout=5.0)
    pmac.setConnectionParams("127.0.0.1", simulator.port)
    assert pmac.connect() is None
    return simulator, pmac


def _stop(simulator, pmac) -> None:
    pmac.disconnect()
    simulator.stop()


def machine_stalls(seconds: float, gap_s: float = 1e-3) -> tuple[float, float, int]:
    """(share of the time in clock gaps over ``gap_s``, the longest gap in s, how many) seen by a
    lone loop reading time.perf_counter for ``seconds``."""
    clock = time.perf_counter
    end, last, gaps = clock() + seconds, clock(), []
    while (now := clock()) < end:
        if now - last > gap_s:
            gaps.append(now - last)
        last = now
    return sum(gaps) / seconds, max(gaps, default=0.0), len(gaps)


def steal_s() -> float:
    """Time the hypervisor has taken from this machine's vCPUs since boot, all of them together
    (``steal`` in /proc/stat, in clock ticks: 10 ms steps), or NaN where there is no such count."""
    try:
        with open("/proc/stat") as f:
            fields = f.readline().split()  # the first line sums every cpu
        return int(fields[8]) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return float("nan")


def machine_tuning() -> str:
    """The settings that decide real-time behaviour here, as found (this benchmark changes none)."""

    def read(path: str) -> str:
        try:
            with open(path) as f:
                return f.read().strip()
        except OSError:
            return "n/a"

    return (
        f"kernel.sched_rt_runtime_us = {read(RT_RUNTIME_PATH)}, cpuidle governor "
        f"{read('/sys/devices/system/cpu/cpuidle/current_governor')} (guest_halt_poll_ns = "
        f"{read('/sys/module/haltpoll/parameters/guest_halt_poll_ns')})"
    )


@dataclass(frozen=True)
class RealTimeFigures:
    missed_share: float  # ticks that started over one tick late
    stalls: int  # runs of consecutive missed ticks
    longest_late_s: float
    jitter_p50_s: float
    jitter_p99_s: float
    stalls_after_slow_replies: int  # the tick before waited over a tick for its replies
    stolen_s: float  # the hypervisor's steal time meanwhile
    round_trip_p50_s: float
    round_trip_p99_s: float


def real_time_run(
    seconds: float, tick: float, rt_priority: int | None, tick_clock: str = "sleep-spin"
) -> RealTimeFigures:
    """The adapter's traffic at one tick per ``tick`` for ``seconds`` against pmac-sim --realtime."""
    n = int(seconds / tick)
    try:
        simulator, pmac = _start(lockstep=False, rt_priority=rt_priority)
    except SimulatorStartError as exc:
        raise SystemExit(f"bench_pmac: the simulator did not start: {exc}") from None
    before = None if rt_priority is None else set_fifo(tick_loop_priority(rt_priority))
    try:
        stolen_before = steal_s()
        gc.freeze()  # as the simulator does: a full collection of the start-up heap stalls for ms
        starts, latency = np.empty(n), np.empty((n, 2))
        t0 = time.perf_counter() + 0.1
        for k in range(n):
            due = t0 + k * tick
            starts[k] = wait_until(due, TICK_CLOCKS[tick_clock]) - due
            for j, line in enumerate((TORQUES, QUERY)):
                a = time.perf_counter()
                pmac.sendCommand(line)
                latency[k, j] = time.perf_counter() - a
        stolen = steal_s() - stolen_before
        pmac.sendCommand("\x0b")
    finally:
        if before is not None:
            restore(before)
        _stop(simulator, pmac)
    missed = starts > tick
    # the first missed tick of each stall
    # what started each stall: the tick before it waited over a tick for its replies (the
    # simulator was off its core), or not (this client itself was late, mostly waking from its sleep)
    first = np.flatnonzero(missed & ~np.concatenate(([False], missed[:-1])))
    slow_reply = sum(1 for k in first if k > 0 and latency[k - 1].sum() > tick)
    return RealTimeFigures(
        float(missed.mean()),
        len(first),
        float(starts.max()),
        float(np.percentile(starts, 50)),
        float(np.percentile(starts, 99)),
        slow_reply,
        stolen,
        float(np.percentile(latency, 50)),
        float(np.percentile(latency, 99)),
    )


def lockstep_real_time_factor(tick: float, seconds: float = 2.0) -> float:
    """Simulated over wall time of the adapter's lock-step traffic, two servo cycles a tick."""
    simulator, pmac = _start(lockstep=True)
    try:
        with (
            socket.create_connection(("127.0.0.1", simulator.side_port)) as s,
            s.makefile("rwb") as f,
        ):
            start = time.perf_counter()
            ticks = int(seconds / tick)
            for _ in range(ticks):
                pmac.sendCommand(TORQUES)
                f.write(b"ADVANCE 2\n")
                f.flush()
                f.readline()
                pmac.sendCommand(QUERY)
            wall = time.perf_counter() - start
    finally:
        _stop(simulator, pmac)
    # the default servo period
    return ticks * 2 * GLOBAL_VARIABLE_DEFAULTS[10] / I10_UNITS_PER_MS * 1e-3 / wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--tick-ms", type=float, default=1.0)
    parser.add_argument(
        "--rt-priority",
        type=int,
        metavar="N",
        help="SCHED_FIFO: the simulator at N, this client at N - 1",
    )
    parser.add_argument(
        "--tick-clock",
        choices=tuple(TICK_CLOCKS),
        default="sleep-spin",
        help="how this client waits for each tick, as the adapter's tick_clock (default sleep-spin)",
    )
    parser.add_argument(
        "--repeats",
        type=int,
        default=1,
        help="real-time runs, each with its own simulator (default 1)",
    )
    args = parser.parse_args()
    if args.rt_priority is not None:
        try:
            check_priority(args.rt_priority, "--rt-priority")
        except ValueError as exc:
            parser.error(str(exc))
    if args.repeats < 1:
        parser.error(f"--repeats {args.repeats}: at least 1")
    tick = args.tick_ms * 1e-3

    print(f"machine: {machine_tuning()}")
    share, longest, count = machine_stalls(args.seconds)
    print(
        f"machine baseline, one process reading the clock for {args.seconds:g} s: {100 * share:.3f} % of the time in "
        f"{count} gaps over 1 ms, the longest {longest * 1e3:.1f} ms"
    )
    scheduling = (
        "default scheduling"
        if args.rt_priority is None
        else f"SCHED_FIFO {args.rt_priority} (simulator), {tick_loop_priority(args.rt_priority)} (client)"
    )
    print(
        f"real-time mode, {args.tick_ms:g} ms tick, {args.seconds:g} s "
        f"({int(args.seconds / tick)} ticks), {scheduling}, "
        f"the client's tick clock {args.tick_clock}:"
    )
    runs = []
    for _ in range(args.repeats):
        r = real_time_run(args.seconds, tick, args.rt_priority, args.tick_clock)
        runs.append(r)
        print(
            f"  missed ticks {100 * r.missed_share:.3f} % (in {r.stalls} stalls, {r.stalls_after_slow_replies} after "
            f"replies that took over a tick, the others the client itself late; the longest "
            f"{r.longest_late_s * 1e3:.1f} ms late)  tick jitter p50 {r.jitter_p50_s * 1e6:.1f} us  p99 "
            f"{r.jitter_p99_s * 1e6:.1f} us  round trip p50 {r.round_trip_p50_s * 1e6:.1f} us  p99 "
            f"{r.round_trip_p99_s * 1e6:.1f} us  steal {r.stolen_s * 1e3:.0f} ms (10 ms steps)"
        )
    if args.repeats > 1:
        missed = [r.missed_share for r in runs]
        print(
            f"  over {args.repeats} runs: missed ticks median {100 * float(np.median(missed)):.3f} % "
            f"(target <= 0.1 %: met in {sum(m <= 1e-3 for m in missed)} of {args.repeats}), jitter p99 median "
            f"{float(np.median([r.jitter_p99_s for r in runs])) * 1e6:.1f} us (target <= 200 us: met in "
            f"{sum(r.jitter_p99_s <= 200e-6 for r in runs)} of {args.repeats})"
        )
    print(
        f"lock-step mode, {args.tick_ms:g} ms ticks of 2 servo cycles: real-time factor "
        f"{lockstep_real_time_factor(tick):.2f}"
    )


if __name__ == "__main__":
    main()
