"""The run log in its own process, so building and writing MCAP messages runs beside the master
loop instead of inside it.

The master copies every component's outputs into one float64 row per step (a few numpy slice
copies) and hands blocks of ROWS_PER_BLOCK rows to the writer process through a pipe. The writer
(``python -m orchestrator.log.writer_process``) turns each block into its messages (Recorder) and writes
them (RunLogger), at a lower priority than the master (nice 10).

Nothing is lost: metadata and the outcome go through the same ordered pipe; if the master dies
without closing the log, the writer sees the pipe's end, records the outcome "aborted" and
finishes the file. In a real-time run the writer keeps off the real-time component's core and
runs under SCHED_IDLE (``keep_off``): at normal priority its bursts of a block's work cost the
loop 1-4 ms ticks; it catches up while the loop waits. The writer ignores SIGINT and SIGTERM:
Ctrl-C, or a SIGTERM sent to the whole process group (systemd, a CI runner), reaches the master,
which stops the loop and closes the log; if the master dies instead, the writer finishes the file
when the pipe ends. If the writer fails (a full disk),
the master's next hand-over raises LogError with the writer's own message, so a run never
continues without its log.

At the end the master waits until the writer says the file is closed (a line "closed" on its
stdout), not for its process to exit, which takes another 6-10 ms (the kernel unmapping numba
and LLVM); a thread reaps it.

Frames on the pipe: a 4-byte little-endian length, then a pickled tuple (both ends are this file,
in the same environment).
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import pickle
import select
import signal
import struct
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Protocol

import numpy as np

from orchestrator.log.mcap_writer import DEFAULT_ENCODING
from orchestrator.log.rows import HEAD, row_layout
from orchestrator.log.writer_spawn import take_writer
from wdpr.errors import WdprError

ROWS_PER_BLOCK = 128  # a killed master loses at most this many steps (0.06 s at 0.5 ms)
# the pipe's buffer (Linux's default 64 KiB holds less than a block): the master
# can run ahead of the writer by several blocks while the writer is briefly slower
PIPE_BYTES = 1 << 20
COALESCED_BLOCKS = 4  # the most blocks the writer takes together when they wait for it (see serve)
WRITER_NICE = 10  # the writer process's nice value, above the master's (see the end of this file)
_LEN = struct.Struct("<I")
# threads that reap writers which closed their file (LogProcess.__exit__), until they exit
_REAPERS: list[threading.Thread] = []


def join_exited_writers(timeout_s: float = 1.0) -> None:
    """Wait (at most ``timeout_s`` in all) for the writers whose files are closed to exit, so
    that this process runs no thread of theirs: a fork is then safe (the report's figure
    processes)."""
    deadline = time.monotonic() + timeout_s
    while _REAPERS:
        _REAPERS[0].join(max(0.0, deadline - time.monotonic()))
        if _REAPERS[0].is_alive():
            return
        _REAPERS.pop(0)


def encode_frame(message: tuple) -> bytes:
    """One frame of the pipe: the length, then the pickled message."""
    data = pickle.dumps(message, protocol=pickle.HIGHEST_PROTOCOL)
    return _LEN.pack(len(data)) + data


class LogError(WdprError, RuntimeError):
    """The log writer process failed; the run stops rather than go on unlogged."""


@dataclass
class LoggedComponent:
    """What the Recorder needs of a component: its outputs are columns column.. of each row."""

    name: str
    outputs: list[str]
    geometry: str | None
    column: int


class LogProcess:
    """Master side: ``with LogProcess(...) as log: log.record(k, t); log.metadata(name, values)``
    (or, from the master's compiled loop, rows written into ``row_buffer()``)."""

    def __init__(
        self,
        path: Path,
        metadata: dict,
        attachments: dict,
        components: dict,
        step_s: float,
        log_every: int,
        compression: str | None = None,  # the encoding's default
        encoding: str = DEFAULT_ENCODING,
    ) -> None:
        self.path = Path(path)
        self._order, self._spans, offset = row_layout(components)
        layout = [
            (c.name, list(c.outputs), c.geometry, a, b)
            for c, (a, b) in zip(self._order, self._spans, strict=True)
        ]
        self.width = offset  # floats in a row
        self.opening = (
            "open",
            str(self.path),
            metadata,
            attachments,
            layout,
            offset,
            step_s,
            log_every,
            compression,
            encoding,
        )  # the first frame
        self._block = np.zeros((ROWS_PER_BLOCK, offset))
        # each row of the block as views, made once: (its [k, t, initial], its (slice, outputs) pairs)
        self._row_views = [
            (
                row[:HEAD],
                tuple(
                    (row[a:b], c.out_values)
                    for c, (a, b) in zip(self._order, self._spans, strict=True)
                ),
            )
            for row in self._block
        ]
        self._rows, self.log_every = 0, log_every
        # set by __enter__: the writer process and its pipes (stdin and stdout are PIPEs)
        self._process: subprocess.Popen[bytes]
        self._stdin: IO[bytes]
        self._stdout: IO[bytes]

    def __enter__(self) -> LogProcess:
        self._process, self._stderr = take_writer()
        self._stdin, self._stdout = pipes_of(self._process)
        # Linux: room for ten blocks, not half of one
        with contextlib.suppress(AttributeError, OSError):
            fcntl.fcntl(self._stdin.fileno(), fcntl.F_SETPIPE_SZ, PIPE_BYTES)
        self._send(self.opening)
        self._stdin.flush()
        return self

    def wait_ready(self) -> None:
        """Block until the writer has opened the file and can keep up (call before the first
        step: it starts while the components initialise)."""
        if self._stdout.readline() != b"ready\n":
            raise LogError(f"the log writer for {self.path} did not start: {self._writer_error()}")

    def keep_off(self, cpus: set[int]) -> None:
        """For a real-time run: keep the writer off these cores (a real-time component's own),
        where its bursts would stall what runs there, and run it under SCHED_IDLE, so that on
        the cores it shares with the master a waking master preempts it at once. (Not for other
        runs: an idle-policy writer woken on the master's core waits there for the master
        instead of moving to the free core; the log then cost 2.2 times the core, not 1.7.)"""
        place_helper(self._process.pid, cpus)

    def _send(self, message: tuple) -> None:
        try:
            self._stdin.write(encode_frame(message))
        except (BrokenPipeError, OSError) as exc:
            raise LogError(
                f"the log writer for {self.path} stopped: {self._writer_error() or exc}"
            ) from exc

    def _writer_error(self) -> str:
        try:
            self._process.wait(5)
        except subprocess.TimeoutExpired:
            return ""
        self._stderr.seek(0)
        lines = self._stderr.read().decode(errors="replace").strip().splitlines()
        return lines[-1] if lines else f"exit status {self._process.returncode}"

    def record(self, k: int, t: float, initial: bool = False) -> None:
        """After step k (which began at t), or the state at t before any step when ``initial``."""
        if k % self.log_every and not initial:
            return
        head, copies = self._row_views[self._rows]
        head[0], head[1], head[2] = k, t, initial
        for view, values in copies:
            view[...] = values
        self._rows += 1
        if self._rows == ROWS_PER_BLOCK:
            self.flush()

    def row_buffer(self) -> tuple[np.ndarray, int]:
        """The block of rows and how many are used, for the master's compiled loop to write
        into (then ``rows_filled``)."""
        return self._block, self._rows

    def rows_filled(self, used: int) -> None:
        """The compiled loop has filled the block's first ``used`` rows: a full block goes."""
        self._rows = used
        if used == ROWS_PER_BLOCK:
            self.flush()

    def fill_row(self, row: np.ndarray, k: int, t: float, initial: bool = False) -> None:
        """Write the writer's row (``width`` floats) for step k into ``row``: [k, t, initial] and
        every component's current outputs."""
        row[0], row[1], row[2] = k, t, initial
        for comp, (a, b) in zip(self._order, self._spans, strict=True):
            row[a:b] = comp.out_values

    def flush(self) -> None:
        if self._rows:
            self._send(("rows", self._block[: self._rows].tobytes()))
            self._rows = 0

    def metadata(self, name: str, values: dict[str, str]) -> None:
        self.flush()
        self._send(("metadata", name, values))

    def __exit__(self, *exc: BaseException | None) -> None:
        try:
            self.flush()
            self._send(("close",))
        except (LogError, OSError):
            pass  # reported below from the exit status
        # the writer is gone: what was buffered for it cannot be flushed
        with contextlib.suppress(OSError):
            self._stdin.close()
        # the file is complete; its exit is not waited for
        if self._stdout.readline() == b"closed\n":
            reaper = threading.Thread(
                target=self._process.wait, name="log writer exit", daemon=True
            )
            reaper.start()
            _REAPERS.append(reaper)
            self._stdout.close()
            self._stderr.close()
            return
        code = self._process.wait()
        self._stdout.close()
        error = self._writer_error() if code else ""
        self._stderr.close()
        if code and exc[0] is None:
            raise LogError(f"the log writer for {self.path} failed: {error}")


def place_helper(pid: int, cpus: set[int]) -> None:
    """Keep a helper process of a real-time run (the log writer, the live view) off ``cpus``, and
    under SCHED_IDLE (or nice 19) on the cores it shares with the master (see LogProcess.keep_off)."""
    if not cpus:
        return
    allowed = os.sched_getaffinity(pid) - set(cpus)
    if not allowed:
        return
    os.sched_setaffinity(pid, allowed)
    try:
        os.sched_setscheduler(pid, os.SCHED_IDLE, os.sched_param(0))
    except (AttributeError, OSError):
        os.setpriority(os.PRIO_PROCESS, pid, 19)


def lower_priority(increment: int) -> None:
    """Raise the nice value of every thread of this process by ``increment`` (Linux's nice is a
    thread's: the threads numpy and numba started at import keep theirs otherwise)."""
    try:
        threads = [int(tid) for tid in os.listdir("/proc/self/task")]
    except OSError:  # no /proc: this thread only
        threads = [0]
    for tid in threads:
        lower_thread_priority(tid, increment)


def lower_thread_priority(tid: int, increment: int) -> None:
    """Raise one thread's nice value by ``increment`` (``tid`` 0: the calling thread); where the
    system does not allow it, the thread stays as it is."""
    with contextlib.suppress(OSError):
        os.setpriority(os.PRIO_PROCESS, tid, os.getpriority(os.PRIO_PROCESS, tid) + increment)


class ByteStream(Protocol):
    """What the writer reads frames from: the master's pipe (PipeReader) or, in the tests and
    benchmarks, an in-memory stream."""

    def read(self, n: int, /) -> bytes: ...


def pipes_of(process: subprocess.Popen[bytes]) -> tuple[IO[bytes], IO[bytes]]:
    """(stdin, stdout) of a helper process started with both as PIPEs."""
    if process.stdin is None or process.stdout is None:
        raise ValueError("the helper process was started without stdin and stdout pipes")
    return process.stdin, process.stdout


def _read_frame(stream: ByteStream) -> tuple | None:
    """The next message, or None at the pipe's end, also inside a frame: a master killed while
    writing one leaves it cut short (its rows are lost; at most one block)."""
    head = stream.read(_LEN.size)
    if len(head) < _LEN.size:
        return None
    size = _LEN.unpack(head)[0]
    data = stream.read(size)
    if len(data) < size:
        return None
    return pickle.loads(data)


class PipeReader:
    """The master's pipe, read through a buffer of our own, so that the writer can tell whether
    more is waiting (``ready``) without blocking."""

    def __init__(self, fd: int) -> None:
        self._fd, self._buffer, self._pos = fd, bytearray(), 0

    def ready(self) -> bool:
        return len(self._buffer) > self._pos or bool(select.select([self._fd], [], [], 0)[0])

    def read(self, n: int) -> bytes:
        """n bytes, or fewer at the pipe's end."""
        while len(self._buffer) - self._pos < n:
            data = os.read(self._fd, max(PIPE_BYTES, n))
            if not data:
                break
            del self._buffer[: self._pos]
            self._pos = 0
            self._buffer += data
        # one copy, not a bytearray slice and then bytes of it
        with memoryview(self._buffer) as view:
            out = bytes(view[self._pos : self._pos + n])
        self._pos += len(out)
        return out


def _ready(stream: ByteStream) -> bool:
    """Whether the next frame can be read without waiting for the master (an in-memory stream,
    as the tests and benchmarks give, always can)."""
    ready = getattr(stream, "ready", None)
    return True if ready is None else ready()


def serve(stream: ByteStream) -> None:
    """Writer side: open the log from the first frame, then write what the master sends.

    Blocks of rows that are already waiting when one arrives (the writer is behind) are written
    together, up to COALESCED_BLOCKS: a block costs the writer about 100 us besides its rows'
    work, and a row about 0.5 us less in a block of 512 than of 128. What a killed master loses
    does not change: the writer still reads everything that reached the pipe."""
    from orchestrator.log.mcap_writer import RunLogger
    from orchestrator.log.recorder import Recorder

    opening = _read_frame(stream)
    if opening is None:  # the master ended before it said what to write: there is no log
        return
    _, path, metadata, attachments, layout, width, step_s, log_every, compression, encoding = (
        opening
    )
    components = {
        name: LoggedComponent(name, outputs, geometry, a)
        for name, outputs, geometry, a, _ in layout
    }
    with RunLogger(Path(path), metadata, attachments, compression, encoding=encoding) as log:
        recorder = Recorder(log, components, step_s, log_every, encoding)
        sys.stdout.write("ready\n")
        sys.stdout.flush()
        pending: list[np.ndarray] = []
        while True:
            message = _read_frame(stream)
            if message is not None and message[0] == "rows":
                pending.append(np.frombuffer(message[1]).reshape(-1, width))
                if len(pending) < COALESCED_BLOCKS and _ready(stream):
                    continue
            if pending:
                recorder.record_block(pending[0] if len(pending) == 1 else np.concatenate(pending))
                pending = []
            if message is None:
                break
            if message[0] == "metadata":
                log.metadata(message[1], message[2])
            elif message[0] == "close":
                return
        log.metadata(
            "outcome",
            {"status": "aborted", "detail": "the master process ended without closing the log"},
        )


if __name__ == "__main__":
    # Ctrl-C and SIGTERM are the master's to handle: sent to the
    # whole group, they would otherwise end the writer before the master closes the log
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    # before the first frame: a spare writer (start_spare) is ready by the time its run starts
    from orchestrator.log.recorder import load_kernels

    load_kernels()
    # Below the master's priority from here on (the threads it starts later inherit it):
    # the writer's two busy threads and the master share two cores, and at equal priority the
    # master lost a third of its core to them. Measured on paper-6dof / honest (2026-12-21, six
    # alternating runs each): the logged run at 0.79x / 0.83x of the compiled core loop's speed
    # (medians) against 0.68x / 0.78x at nice 0. The writer still gets a whole core when one is
    # free, and a writer that falls behind holds the master back through the pipe, nothing lost.
    lower_priority(WRITER_NICE)
    serve(PipeReader(sys.stdin.fileno()))
    # The file is closed and complete. Skip the interpreter's teardown (unloading numpy, numba,
    # llvmlite: 0.1-0.2 s), which the master would otherwise wait for at the end of every run.
    sys.stdout.write("closed\n")
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)
