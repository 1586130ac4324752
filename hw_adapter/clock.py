"""Waiting on the wall clock for real-time loops (the adapter's tick, the benchmark's client).

``time.sleep`` alone wakes 50-100 us late (timer slack plus the wake-up itself, more on a VM);
spinning alone keeps a core busy, and two spinning processes on a small machine get preempted
for whole scheduler slices (milliseconds). So, by default ("sleep-spin"): sleep until ``SPIN_S``
before the deadline, then spin.
"""

from __future__ import annotations

import math
import time

SPIN_S = 250e-6  # the last part of a wait, spent spinning
# How a tick loop waits (the adapter's ``tick_clock``, bench_pmac's ``--tick-clock``): the part of
# each wait it spends spinning. "spin" keeps its core from ever going idle: on our VM an idle core
# is at times woken tens of ms late by the host (seen in a scheduler trace), which a loop at
# SCHED_FIFO meets as its only stalls. It takes the core whole, so other threads there run only
# in the kernel's leftovers for them (at SCHED_FIFO, the fair server's 50 ms a second).
TICK_CLOCKS = {"sleep-spin": SPIN_S, "spin": math.inf}


def wait_until(deadline_s: float, spin_s: float = SPIN_S) -> float:
    """Return at ``deadline_s`` on ``time.perf_counter``'s clock (at once if it has passed);
    the time it returned."""
    rest = deadline_s - time.perf_counter()
    if rest > spin_s:
        time.sleep(rest - spin_s)
    while (now := time.perf_counter()) < deadline_s:
        pass
    return now
