"""Real-time scheduling for the servo loop and the tick loop: SCHED_FIFO, as a lab PC runs them.

At the default policy the kernel shares a core between our loop and whatever else wants it; on
our VM the host's agent (at nice -10) and kernel threads take 1-9 ms at a time, and those stalls
decide the share of missed ticks (docs/reproduction.md). A SCHED_FIFO thread runs before every
such thread. It needs root, CAP_SYS_NICE or an RLIMIT_RTPRIO (``rtprio`` in
/etc/security/limits.conf) of at least the priority asked.

A thread that never sleeps (the simulator's spinning servo clock) meets the kernel's RT
throttling: with ``kernel.sched_rt_runtime_us`` below ``kernel.sched_rt_period_us`` (the default
0.95 s of 1 s) the kernel stops it for the rest of each period, 50 ms a second. Such a loop needs
``sysctl kernel.sched_rt_runtime_us=-1``, which this module never sets: it is the machine's
owner's choice. (Since Linux 6.12 the fair server still gives other threads on that core 50 ms a
second, so they are not starved for good; before, they were, for the whole run.)
"""

from __future__ import annotations

import os
import resource
from dataclasses import dataclass

RT_RUNTIME_PATH = "/proc/sys/kernel/sched_rt_runtime_us"
RT_PERIOD_PATH = "/proc/sys/kernel/sched_rt_period_us"


class RealtimePriorityError(RuntimeError):
    """A real-time priority that cannot be had here; the message says why and what would allow it."""


def fifo_range() -> tuple[int, int]:
    """The SCHED_FIFO priorities this system has (1..99 on Linux)."""
    if not hasattr(os, "SCHED_FIFO"):
        raise RealtimePriorityError("SCHED_FIFO is not available on this system (Linux only)")
    return os.sched_get_priority_min(os.SCHED_FIFO), os.sched_get_priority_max(os.SCHED_FIFO)


def check_priority(value: object, what: str) -> int:
    """``value`` as a SCHED_FIFO priority, or ValueError naming ``what``, the value and the range."""
    low, high = fifo_range()
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise ValueError(
            f"{what} = {value!r}: a SCHED_FIFO priority is an integer in {low}..{high}"
        )
    return value


def tick_loop_priority(servo_priority: int) -> int:
    """The tick loop's SCHED_FIFO priority beside a servo loop at ``servo_priority``: one below,
    so that on a shared core the servo cycle comes first (and never below the lowest, 1)."""
    return max(1, servo_priority - 1)


def throttle_problem(
    loop: str = "servo loop",
    instead: str = "use the sleeping servo clock",
    runtime_path: str | None = None,
    period_path: str | None = None,
) -> str | None:
    """Why ``loop``, a thread that never sleeps, would be stopped by RT throttling here, or None
    (the kernel's settings, or those files); ``instead``: the other way out."""
    try:
        with open(runtime_path or RT_RUNTIME_PATH) as f:
            runtime_us = int(f.read())
        with open(period_path or RT_PERIOD_PATH) as f:
            period_us = int(f.read())
    except (OSError, ValueError):
        return None  # no such setting (not Linux, or a kernel without RT throttling)
    if runtime_us < 0 or runtime_us >= period_us:
        return None
    stopped_ms = (period_us - runtime_us) / 1e3
    return (
        f"RT throttling is on (kernel.sched_rt_runtime_us = {runtime_us} of kernel.sched_rt_period_us = "
        f"{period_us}): a spinning {loop} at SCHED_FIFO would be stopped for {stopped_ms:.0f} ms of every "
        f"{period_us / 1e3:.0f} ms; turn it off (as root: sysctl kernel.sched_rt_runtime_us=-1) or {instead}"
    )


@dataclass(frozen=True)
class Scheduling:
    """A thread's scheduling policy and priority, to be given back later."""

    policy: int
    priority: int

    def describe(self) -> str:
        policy = self.policy & ~getattr(os, "SCHED_RESET_ON_FORK", 0)
        names = {
            getattr(os, n): n
            for n in ("SCHED_OTHER", "SCHED_FIFO", "SCHED_RR", "SCHED_BATCH", "SCHED_IDLE")
            if hasattr(os, n)
        }
        name = names.get(policy, f"policy {policy}")
        return (
            f"{name} {self.priority}"
            if policy in (getattr(os, "SCHED_FIFO", -1), getattr(os, "SCHED_RR", -1))
            else name
        )


def current() -> Scheduling:
    """The calling thread's scheduling."""
    return Scheduling(os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)


def set_fifo(priority: int) -> Scheduling:
    """Run the calling thread (Linux: pid 0 is the thread, not the process) at SCHED_FIFO
    ``priority``; returns what it had, for ``restore``. Processes it starts from then on begin at
    the default policy (SCHED_RESET_ON_FORK). Raises RealtimePriorityError saying what would
    allow it when the system refuses."""
    before = current()
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO | os.SCHED_RESET_ON_FORK, os.sched_param(priority))
    except PermissionError as exc:
        soft, _ = resource.getrlimit(resource.RLIMIT_RTPRIO)
        raise RealtimePriorityError(
            f"SCHED_FIFO priority {priority} refused ({exc.strerror}): it needs root, CAP_SYS_NICE or an "
            f"RLIMIT_RTPRIO of at least {priority} (this process has {soft}; 'rtprio' in /etc/security/limits.conf)"
        ) from exc
    return before


def restore(before: Scheduling) -> None:
    """Give the calling thread back the scheduling ``set_fifo`` returned. The reset-on-fork flag
    stays: a thread let in by RLIMIT_RTPRIO alone may not clear it, and at the default policy it
    only keeps a child from inheriting a negative nice value."""
    os.sched_setscheduler(
        0, before.policy | os.SCHED_RESET_ON_FORK, os.sched_param(before.priority)
    )
