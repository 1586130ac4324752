"""The live view in its own process, as the log writer is: the master hands it one row of every
component's outputs when a publication is due (about 50 a second), and the process
(``python -m orchestrator.log.live_process``) turns it into the messages and serves them
(orchestrator.log.live_view, in the process: foxglove-sdk's server and its sending threads).

Why a process: in the master, the server's threads ran on the master's core; in a real-time
PMAC run with a client subscribed, 3.5 % of the ticks were late against 0.26 % without a client
(one 10 s run each, `realtime`). Here, as the log writer, the process keeps off a real-time
component's cores and runs under SCHED_IDLE there (``keep_off``), and costs the master a row
copy and a pipe write per publication. It ignores SIGINT and SIGTERM (the master's to handle)
and ends with the pipe.
"""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys
import time
from types import SimpleNamespace
from typing import IO

import numpy as np

from fmu_runtime.build import REPO
from orchestrator.log.live_view import PERIOD_S
from orchestrator.log.mcap_writer import DEFAULT_ENCODING
from orchestrator.log.rows import row_layout
from orchestrator.log.writer_process import (
    ByteStream,
    PipeReader,
    _read_frame,
    encode_frame,
    pipes_of,
    place_helper,
)
from wdpr.errors import WdprError


class LivePublisher:
    """Master side: ``maybe_publish(t)`` after a step; ``url`` once ``start`` returns."""

    def __init__(
        self,
        components: dict,
        step_s: float,
        host: str,
        port: int,
        period_s: float = PERIOD_S,
        encoding: str = DEFAULT_ENCODING,
    ) -> None:
        self._order, self._spans, offset = row_layout(components)
        self._row = np.zeros(offset)
        layout = [
            (c.name, list(c.outputs), c.geometry, a, b)
            for c, (a, b) in zip(self._order, self._spans, strict=True)
        ]
        self._opening = ("open", layout, offset, step_s, host, port, period_s, encoding)
        self.period_s, self._due = period_s, 0.0
        self.url = ""
        # set by start(): the view's process and its pipes
        self._process: subprocess.Popen[bytes] | None = None
        self._stdin: IO[bytes] | None = None

    def start(self) -> str:
        process = subprocess.Popen(
            [sys.executable, "-m", "orchestrator.log.live_process"],
            cwd=REPO,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
        )
        self._process = process
        self._stdin, stdout = pipes_of(process)
        self._stdin.write(encode_frame(self._opening))
        self._stdin.flush()
        line = stdout.readline().decode().strip()
        if not line.startswith("ready "):
            process.wait(10)
            said = process.stderr.read() if process.stderr is not None else b""
            error = said.decode(errors="replace").strip().splitlines()
            raise WdprError(
                error[-1]
                if error
                else f"the live view's process did not start (exit {process.returncode})"
            )
        self.url = line.split(" ", 1)[1]
        return self.url

    def keep_off(self, cpus: set[int]) -> None:
        if self._process is not None:
            place_helper(self._process.pid, cpus)

    def publish(self, k: int, t: float, initial: bool = False) -> None:
        row = self._row
        row[0], row[1], row[2] = k, t, initial
        for comp, (a, b) in zip(self._order, self._spans, strict=True):
            row[a:b] = comp.out_values
        if self._stdin is None:  # not started
            return
        try:
            self._stdin.write(encode_frame(("row", row.tobytes())))
            self._stdin.flush()
        except (BrokenPipeError, OSError):  # the view is gone: the run goes on without it
            pass

    def maybe_publish(self, k: int, t: float) -> None:
        now = time.perf_counter()
        if now >= self._due:
            self._due = now + self.period_s
            self.publish(k, t)

    def close(self) -> None:
        if self._process is None or self._stdin is None:
            return
        with contextlib.suppress(OSError):
            self._stdin.close()
        try:
            self._process.wait(10)
        except subprocess.TimeoutExpired:
            self._process.kill()
            self._process.wait()
        for stream in (self._process.stdout, self._process.stderr):
            if stream is not None:
                stream.close()


def serve(stream: ByteStream) -> None:
    from orchestrator.log.live_view import LiveView

    opening = _read_frame(stream)
    if opening is None:  # the master ended before it said what to serve
        return
    _, layout, width, step_s, host, port, period_s, encoding = opening
    row = np.zeros(width)
    components = {
        name: SimpleNamespace(name=name, outputs=outputs, geometry=geometry, out_values=row[a:b])
        for name, outputs, geometry, a, b in layout
    }
    view = LiveView(components, step_s, host, port, period_s, encoding)
    sys.stdout.write(f"ready {view.url}\n")
    sys.stdout.flush()
    try:
        while (message := _read_frame(stream)) is not None:
            if message[0] == "row":
                row[:] = np.frombuffer(message[1])
                view.publish(float(row[1]), bool(row[2]))
    finally:
        view.close()


if __name__ == "__main__":
    import signal

    # the master's to handle (see the module docstring)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    try:
        serve(PipeReader(sys.stdin.fileno()))
    except WdprError as exc:
        sys.stderr.write(f"{exc}\n")
        sys.exit(2)
    sys.stdout.flush()
    os._exit(0)
