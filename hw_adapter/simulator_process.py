"""The simulated Turbo PMAC (``wdpr-cosim pmac-sim``) in a process of its own, on two free
loopback ports: the PMAC Ethernet port and the side channel (lock-step ADVANCE, FAULT).

Used by the adapter and by benchmarks/bench_pmac.py, so both start it the same way.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import tempfile
from dataclasses import dataclass, field
from typing import IO

from fmu_runtime.build import REPO

BANNER = "simulated Turbo PMAC on"  # the first line pmac-sim prints once it listens


class SimulatorStartError(RuntimeError):
    """pmac-sim did not print its banner; the message says what it printed and how it ended."""


@dataclass
class SimulatorProcess:
    process: subprocess.Popen
    port: int
    side_port: int
    stderr: IO[bytes]  # its command log: a file, which no reader has to drain (a pipe could fill)
    # the core it has to itself (``give_it_a_core``), if any
    own_cpus: set[int] = field(default_factory=set)
    # this process's cores before it gave one away; restored by stop()
    caller_cpus: set[int] | None = None

    def stop(self, timeout_s: float = 10.0) -> None:
        """Stop it, and give this process back the core it had given the simulator."""
        try:
            self.process.terminate()
            self.process.wait(timeout_s)
            if self.process.stdout is not None:
                self.process.stdout.close()
            self.stderr.close()
        finally:
            if self.caller_cpus is not None:
                os.sched_setaffinity(0, self.caller_cpus)
                self.caller_cpus, self.own_cpus = None, set()


def give_it_a_core(process: subprocess.Popen) -> tuple[set[int], set[int]] | None:
    """Run a spinning simulator on a core of its own, as a controller's servo processor has: the
    last core this process may use, and this process on the others. On a shared core the master
    or the log writer preempts the servo loop for whole scheduler slices (1-4 ms stalls,
    measured). Returns (this process's cores before, the simulator's), or None with fewer than
    two cores (or no core placement, off Linux)."""
    cpus = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
    if len(cpus) < 2:
        return None
    os.sched_setaffinity(process.pid, {cpus[-1]})
    os.sched_setaffinity(0, set(cpus[:-1]))
    return set(cpus), {cpus[-1]}


def free_ports(n: int) -> list[int]:
    """``n`` different loopback TCP ports nobody listens on now (all held open while chosen, so
    that the kernel cannot hand out one twice)."""
    sockets = [socket.socket() for _ in range(n)]
    try:
        for s in sockets:
            s.bind(("127.0.0.1", 0))
        return [s.getsockname()[1] for s in sockets]
    finally:
        for s in sockets:
            s.close()


def start_simulator(
    geometry: str = "feasible",
    lockstep: bool = False,
    servo_clock: str = "spin",
    own_core: bool = False,
    rt_priority: int | None = None,
) -> SimulatorProcess:
    """Start pmac-sim and wait for its banner; with ``own_core``, on a core of its own
    (``give_it_a_core``, done while it starts; ``stop`` undoes it); with ``rt_priority``, its
    servo loop at that SCHED_FIFO priority (hw_adapter/realtime_priority.py). Raises
    SimulatorStartError with the banner it got instead, its exit status and its last lines on
    stderr (a refused priority is said there)."""
    port, side = free_ports(2)
    args = (
        [
            sys.executable,
            "-m",
            "orchestrator.commands.cli",
            "pmac-sim",
            "--port",
            str(port),
            "--geometry",
            geometry,
            "--lockstep-port",
            str(side),
        ]
        + (["--lockstep"] if lockstep else ["--servo-clock", servo_clock])
        + ([] if rt_priority is None else ["--rt-priority", str(rt_priority)])
    )
    # open for the simulator's whole life (its last words are read from it): no `with`
    stderr = tempfile.TemporaryFile()  # noqa: SIM115
    process = subprocess.Popen(args, cwd=REPO, stdout=subprocess.PIPE, stderr=stderr, text=True)
    caller_cpus, own_cpus = (give_it_a_core(process) if own_core else None) or (None, set())
    if process.stdout is None:  # (opened as a PIPE above)
        raise RuntimeError("pmac-sim was started without a stdout pipe")
    banner = process.stdout.readline()
    if BANNER not in banner:
        code: int | str
        try:
            code = process.wait(2.0)  # its stdout closed: it is exiting, or it said something else
        except subprocess.TimeoutExpired:
            code = "none (still running)"
        stderr.seek(0)
        said = stderr.read().decode(errors="replace").strip().splitlines()[-5:]
        process.kill()
        process.wait()
        process.stdout.close()
        stderr.close()
        if caller_cpus is not None:
            os.sched_setaffinity(0, caller_cpus)
        raise SimulatorStartError(
            f"{banner.strip() or 'no banner'}; exit status {code}; "
            f"its last words: {' | '.join(said) or '(none)'}"
        )
    return SimulatorProcess(process, port, side, stderr, own_cpus, caller_cpus)
