"""The simulated Turbo PMAC on loopback: can it serve a 1 kHz control tick in real time?

    python benchmarks/bench_pmac.py [--seconds 10] [--tick-ms 1.0]

Real-time mode: `wdpr-cosim pmac-sim --realtime` in its own process, on a core of its own (as
the adapter places it; this client on the other cores); the client sends one
batched torque line and one encoder query per tick (what the adapter sends), paced on the wall
clock (sleep, then spin the last 250 us: hw_adapter.clock). Prints the share of missed ticks (a
tick that starts more than one tick late) and in how many stalls they came, tick jitter (start
time minus schedule) p50/p99, what started each stall (replies that took over a tick, or the
client itself), and the command round-trip latency p50/p99. Lock-step
mode: the real-time factor of the same traffic with two servo cycles advanced per tick.
Targets (issue 6): missed <= 0.1 %, jitter p99 <= 200 us.

First, as a baseline for the real-time figures, how much the machine itself stalls: one process
reading the clock in a loop, nothing else running, for as long as the real-time test. On a
shared VM it loses whole milliseconds, at times 100 ms and more, to the host; a tick loop cannot
miss fewer ticks than the time the machine takes away.
"""

from __future__ import annotations

import argparse
import gc
import socket
import time

import numpy as np
from dls_pmaclib.dls_pmacremote import PmacEthernetInterface

from hw_adapter.adapter import QUERY  # the adapter's own per-tick query
from hw_adapter.clock import wait_until
from hw_adapter.servo import GLOBAL_VARIABLE_DEFAULTS, I10_UNITS_PER_MS
from hw_adapter.simulator_process import start_simulator

TORQUES = "".join(f"#{i}O{0.5 * (-1) ** i:.4f}" for i in range(1, 9))


def _start(lockstep: bool):
    """The simulator and a client; in real time placed as the adapter places them (the simulator
    on a core of its own, this process on the others)."""
    simulator = start_simulator(lockstep=lockstep, own_core=not lockstep)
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--tick-ms", type=float, default=1.0)
    args = parser.parse_args()
    tick = args.tick_ms * 1e-3
    n = int(args.seconds / tick)

    share, longest, count = machine_stalls(args.seconds)
    print(f"machine baseline, one process reading the clock for {args.seconds:g} s: {100 * share:.3f} % of the time in "
          f"{count} gaps over 1 ms, the longest {longest * 1e3:.1f} ms")
    simulator, pmac = _start(lockstep=False)
    gc.freeze()  # as the simulator does: a full collection of the start-up heap stalls for ms
    starts, latency = np.empty(n), np.empty((n, 2))
    t0 = time.perf_counter() + 0.1
    for k in range(n):
        due = t0 + k * tick
        starts[k] = wait_until(due) - due
        for j, line in enumerate((TORQUES, QUERY)):
            a = time.perf_counter()
            pmac.sendCommand(line)
            latency[k, j] = time.perf_counter() - a
    pmac.sendCommand("\x0b")
    _stop(simulator, pmac)
    lat = latency.ravel() * 1e6
    print(f"real-time mode, {args.tick_ms:g} ms tick, {args.seconds:g} s ({n} ticks):")
    missed = starts > tick
    first = np.flatnonzero(missed & ~np.concatenate(([False], missed[:-1])))  # the first missed tick of each stall
    print(f"  missed ticks {100 * missed.mean():.3f} % (in {len(first)} stalls, the longest "
          f"{starts.max() * 1e3:.1f} ms late)   tick jitter p50 {np.percentile(starts, 50) * 1e6:.1f} us  "
          f"p99 {np.percentile(starts, 99) * 1e6:.1f} us")
    # what started each stall: the tick before it waited over a tick for its replies (the
    # simulator was off its core), or not (this client itself was late, mostly waking from its sleep)
    slow_reply = np.array([k > 0 and latency[k - 1].sum() > tick for k in first], dtype=bool)
    print(f"  stalls after replies that took over a tick: {int(slow_reply.sum())}; the others (the client "
          f"itself late): {int((~slow_reply).sum())}")
    print(f"  command round trip p50 {np.percentile(lat, 50):.1f} us  p99 {np.percentile(lat, 99):.1f} us")

    simulator, pmac = _start(lockstep=True)
    s = socket.create_connection(("127.0.0.1", simulator.side_port))
    f = s.makefile("rwb")
    start = time.perf_counter()
    ticks = int(2.0 / tick)
    for _ in range(ticks):
        pmac.sendCommand(TORQUES)
        f.write(b"ADVANCE 2\n")
        f.flush()
        f.readline()
        pmac.sendCommand(QUERY)
    wall = time.perf_counter() - start
    simulated = ticks * 2 * GLOBAL_VARIABLE_DEFAULTS[10] / I10_UNITS_PER_MS * 1e-3  # the default servo period
    print(f"lock-step mode: {ticks} ticks of 2 servo cycles, {simulated:.2f} s simulated in {wall:.2f} s: "
          f"real-time factor {simulated / wall:.2f}")
    f.close()
    s.close()
    _stop(simulator, pmac)


if __name__ == "__main__":
    main()
