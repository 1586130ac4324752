"""Waiting on the wall clock for real-time loops (the adapter's tick, the benchmark's client).

``time.sleep`` alone wakes 50-100 us late (timer slack plus the wake-up itself, more on a VM);
spinning alone keeps a core busy, and two spinning processes on a small machine get preempted
for whole scheduler slices (milliseconds). So: sleep until ``SPIN_S`` before the deadline, then
spin.
"""

from __future__ import annotations

import time

SPIN_S = 250e-6  # the last part of a wait, spent spinning


def wait_until(deadline_s: float, spin_s: float = SPIN_S) -> float:
    """Return at ``deadline_s`` on ``time.perf_counter``'s clock (at once if it has passed);
    the time it returned."""
    rest = deadline_s - time.perf_counter()
    if rest > spin_s:
        time.sleep(rest - spin_s)
    while (now := time.perf_counter()) < deadline_s:
        pass
    return now
