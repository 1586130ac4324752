"""Starting a log writer process, with the standard library only: the command line starts one
before it imports anything else (``orchestrator.commands.cli``), so that the writer's own start
(Python, numpy, numba and the log's code imported, its compiled kernels loaded: 0.9 s on this
machine) overlaps the command's imports (a second) instead of following them. The writer
itself is ``orchestrator.log.writer_process``."""

from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path
from typing import IO

REPO = Path(__file__).resolve().parents[2]
Writer = tuple["subprocess.Popen[bytes]", IO[bytes]]  # the process and its standard error's file


def spawn_writer() -> Writer:
    """A log writer process waiting for its first frame, and the file of its standard error."""
    stderr = tempfile.TemporaryFile()  # noqa: SIM115 (the writer's, for its life; LogProcess closes it)
    process = subprocess.Popen(
        [sys.executable, "-m", "orchestrator.log.writer_process"],
        cwd=REPO,
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=stderr,
    )
    return process, stderr


# a writer started ahead of its run, for the next LogProcess to take (start_spare)
SPARE: list[Writer] = []


def start_spare() -> None:
    """Start a log writer now, for the next run's log to take: its start is what a run's
    start-up waits for, not the FMUs (0.3 s); started before the scenario is read and the
    components are built, it is ready when they are. One that no run takes ends when this
    process does, or at discard_spare (its pipe closes before it was told what to write)."""
    if not SPARE:
        SPARE.append(spawn_writer())


def take_writer() -> Writer:
    """The spare writer if one is running, else a new one."""
    while SPARE:
        process, stderr = SPARE.pop()
        if process.poll() is None:
            return process, stderr
        stderr.close()
    return spawn_writer()


def discard_spare() -> None:
    """End a spare that no run took (at the end of the command that started it: a later run in
    this process, under other limits or settings, must not inherit it)."""
    while SPARE:
        process, stderr = SPARE.pop()
        if process.stdin is not None:
            process.stdin.close()  # it ends at the pipe's end, having written nothing
        if process.stdout is not None:
            process.stdout.close()
        stderr.close()
        try:
            process.wait(5)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()
