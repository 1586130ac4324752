"""A run's figures drawn by forked processes, which say which files they wrote.

Two ways to start one:

- :func:`draw_in_child` forks a child that draws a part of the figures of a run already read
  (orchestrator.report.figures.write_figures draws the other part meanwhile);
- :class:`FigureWorker` forks a child *before* the log is read (the report command, at its very
  start: :func:`start_spare`): it imports matplotlib, without the docstrings matplotlib writes
  for its artists (orchestrator.report.matplotlib_loading), and draws a first figure (0.3 s
  on this machine, 0.5 s with the docstrings) while this process reads the log and computes the
  metrics;
  then it takes the run, pickled once into a private temporary file whose name goes down a pipe,
  and draws the report's figures with ``write_figures`` (itself on two processes). So this
  process never loads matplotlib, and the machine's work is what it was: one import of each, the
  figures on two processes. (Two workers forked early, one a half each, import matplotlib twice: on two
  cores that lost more than the overlap won.) The metrics' series that the figures use travel
  with the run (``RunData.derived``), so the worker does not compute them again.

A child that fails exits non-zero, silently; the caller then draws its part itself, where an
error is raised and reported as usual. A child never outlives the command's wait for it: a
parent that stops early closes the pipe, and the child, seeing its end, exits without drawing.
Fork only where it is safe: not on a system without ``fork``, and not beside other Python
threads (the run command's writer threads, a live view).

Written here, not with multiprocessing or concurrent.futures: their pools start their workers
through their own machinery (spawn, or fork when they choose), and this worker must be forked
before the log is loaded, and fall back to drawing here.
"""

from __future__ import annotations

import contextlib
import gc
import os
import pickle
import signal
import sys
import tempfile
import threading
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from orchestrator.report.matplotlib_loading import load_matplotlib_without_set_docs

if TYPE_CHECKING:
    from orchestrator.log.reader import RunData

_NOTHING = b""  # the request of a parent that has no run to give: exit
Request = tuple["RunData", Path, bool]  # a run, the folder of its figures, and whether all of them


def can_fork() -> bool:
    return hasattr(os, "fork") and threading.active_count() == 1


def _read_all(fd: int) -> bytes:
    parts = []
    while chunk := os.read(fd, 65536):
        parts.append(chunk)
    return b"".join(parts)


def _write_all(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view) :]


def _draw(part: str, run: RunData, folder: Path, every: bool) -> list[Path]:
    from orchestrator.report import figures

    draw: Callable[[RunData, Path, bool], list[Path]] = getattr(figures, part)
    return draw(run, folder, every)


class FigureChild:
    """One forked child drawing a part of the figures (a function of
    orchestrator.report.figures); :meth:`written` waits for it."""

    def __init__(self, pid: int, request_fd: int | None, result_fd: int) -> None:
        self.pid, self.request_fd, self.result_fd = pid, request_fd, result_fd

    @classmethod
    def fork(cls, part: str, given: Request | None) -> FigureChild:
        """A child drawing ``part`` of ``given`` (run, folder, every), or, with None, of the run
        that :meth:`send` names later (it loads matplotlib meanwhile)."""
        request_r, request_w = os.pipe() if given is None else (-1, -1)
        result_r, result_w = os.pipe()
        sys.stdout.flush()
        sys.stderr.flush()
        pid = os.fork()
        if pid == 0:  # the child: never returns, and exits 1 on any exception, saying nothing
            code = 1
            # no garbage collection in a child that lives a second: matplotlib's import makes
            # objects by the hundred thousand (0.47-0.51 s against 0.50-0.53 s for the import
            # and warm-up, five alternating runs, 2026-12-24), and drawing keeps it off anyway
            gc.disable()
            try:
                os.close(result_r)
                if given is None:
                    os.close(request_w)
                    given = _wait_for_run(request_r)
                if given is not None:
                    written = _draw(part, *given)
                    _write_all(result_w, "\n".join(str(p) for p in written).encode())
                code = 0
            finally:
                os._exit(code)
        os.close(result_w)
        if given is None:
            os.close(request_r)
        return cls(pid, request_w if given is None else None, result_r)

    def send(self, path: Path | None) -> None:
        """Name the pickled (run, folder, every) to draw, or None: nothing to draw, exit."""
        if self.request_fd is None:
            return
        try:
            _write_all(self.request_fd, _NOTHING if path is None else str(path).encode())
        except OSError:  # the child is gone: written() says it failed
            pass
        finally:
            os.close(self.request_fd)
            self.request_fd = None

    def kill(self) -> None:
        """End a child that was given no run (it has written nothing), and reap it."""
        with contextlib.suppress(ProcessLookupError):
            os.kill(self.pid, signal.SIGKILL)
        if self.request_fd is not None:
            os.close(self.request_fd)
            self.request_fd = None
        os.close(self.result_fd)
        os.waitpid(self.pid, 0)

    def written(self) -> list[Path] | None:
        """The files the child wrote, in its order, or None if it failed."""
        self.send(None)  # a child still waiting for a run: none comes
        try:
            result = _read_all(self.result_fd)
        finally:
            os.close(self.result_fd)
        _, status = os.waitpid(self.pid, 0)
        if os.waitstatus_to_exitcode(status) != 0:
            return None
        return [Path(line) for line in result.decode().splitlines()]


def _wait_for_run(request_fd: int) -> Request | None:
    """In a FigureWorker's child: load matplotlib, then wait for the run (None: nothing to do)."""
    load_matplotlib_without_set_docs()
    from orchestrator.report import figures  # noqa: F401  (the figures' modules, loaded now)
    from orchestrator.report.figure_drawing import warm_up

    warm_up()
    request = _read_all(request_fd)
    os.close(request_fd)
    if request == _NOTHING:
        return None
    with open(request.decode(), "rb") as f:
        run, folder, every = pickle.load(f)
    return run, folder, every


def draw_in_child(part: str, run: RunData, folder: Path, every: bool) -> FigureChild | None:
    """A child drawing ``part`` of this run now, or None where forking is not safe."""
    return FigureChild.fork(part, (run, folder, every)) if can_fork() else None


class FigureWorker:
    """The child forked before the run is read (see the module docstring). A context manager:
    leaving it without :meth:`draw` lets the child go without drawing."""

    def __init__(self) -> None:
        self.child = FigureChild.fork("write_figures", None) if can_fork() else None

    def __enter__(self) -> FigureWorker:
        return self

    def __exit__(self, *exc: object) -> None:
        if self.child is not None:
            self.child.written()
            self.child = None

    def draw(self, run: RunData, folder: Path, every: bool = False) -> list[Path]:
        """The report's figures of ``run`` in ``folder`` (``every``: both sections'), in
        write_figures' order: by the child, or here if it failed, if the run found no room in
        the temporary folder, or if none could be forked."""
        folder.mkdir(parents=True, exist_ok=True)
        written = None
        if self.child is not None:
            child, self.child = self.child, None
            name = None
            try:
                fd, name = tempfile.mkstemp(prefix="wdpr-figures-", suffix=".pickle")
                with os.fdopen(fd, "wb") as f:
                    pickle.dump((run, folder, every), f, protocol=pickle.HIGHEST_PROTOCOL)
                child.send(Path(name))
            except OSError:  # no room for the run (a full disk): the child gets none
                pass
            finally:
                written = child.written()  # a child given no run exits without drawing
                if name is not None:
                    with contextlib.suppress(OSError):
                        os.unlink(name)
        return written if written is not None else _draw("write_figures", run, folder, every)


# the report command's worker, forked before the command's own imports (see start_spare)
_spare: list[FigureWorker] = []


def start_spare() -> None:
    """Fork a FigureWorker now, at the start of a `wdpr-cosim report` (before the command's
    imports and argument parsing, 0.15-0.2 s of a report), for :func:`take_spare`;
    :func:`discard_spare` ends it if no report took it."""
    if can_fork() and not _spare:
        _spare.append(FigureWorker())


def take_spare() -> FigureWorker:
    """The worker :func:`start_spare` forked, or one forked now."""
    return _spare.pop() if _spare else FigureWorker()


def discard_spare() -> None:
    """End the spare worker if no report took it (bad arguments, --help): killed, as it has
    written nothing (it writes only once it is given a run)."""
    while _spare:
        child = _spare.pop().child
        if child is not None:
            child.kill()
