"""The plan of the master's compiled loop (``master_loop.c``): what orchestrator/cosim/master.py's
Python loop does each step, as addresses the C loop reads, made once after the components are
initialised. The master uses it when every component offers a compiled step (an FMU with its
compiled fmu_step plan, a signal block with its numba kernel step) and the library is there;
otherwise, or with ``WDPR_COSIM_PYTHON_MASTER=1``, it steps in Python. Both give the same log bit
for bit (tests/orchestrator/test_master_loop.py).

A batch of steps is one ctypes call, which releases the GIL; the Python around it is per batch
(the stop check, the progress bar, the live view), not per step.
"""

from __future__ import annotations

import ctypes
import os
from collections.abc import Callable, Sequence
from typing import Protocol

import numpy as np

from component_api.component import Component, NativeStep
from orchestrator.cosim import fmu_step
from orchestrator.log.rows import row_layout

DISABLE = "WDPR_COSIM_PYTHON_MASTER"
_size = ctypes.c_size_t
_pointer = ctypes.c_void_p


class RowLog(Protocol):
    """What the master logs into: a row per logged step (orchestrator/log/rows.py's layout).
    The Python loop calls ``record``; the compiled loop writes rows straight into the log's
    buffer (``row_buffer``: the rows and how many are used) and then says how many are used
    (``rows_filled``, which hands a full buffer on). A step k is logged when k is a multiple
    of ``log_every``."""

    log_every: int

    def record(self, k: int, t: float, initial: bool = False) -> None: ...

    def row_buffer(self) -> tuple[np.ndarray, int]: ...

    def rows_filled(self, used: int) -> None: ...


class Gather(ctypes.Structure):
    _fields_ = [
        ("dst", _pointer),
        ("dst_index", _pointer),
        ("src", _pointer),
        ("src_index", _pointer),
        ("n", _size),
    ]


class RowCopy(ctypes.Structure):
    _fields_ = [("column", _size), ("src", _pointer), ("n", _size)]


class Entry(ctypes.Structure):
    _fields_ = [
        ("kind", ctypes.c_int),
        ("n_copies", _size),
        ("copies", _pointer),
        ("n_gathers", _size),
        ("gathers", _pointer),
        ("fmu", _pointer),
        ("kernel", _pointer),
        ("table", _pointer),
    ]


class MasterPlan(ctypes.Structure):
    _fields_ = [
        ("n_entries", _size),
        ("entries", _pointer),
        ("jacobi", ctypes.c_int),
        ("n_snapshots", _size),
        ("snapshots", _pointer),
        ("h", ctypes.c_double),
        ("rows", _pointer),
        ("width", _size),
        ("capacity", _size),
        ("used", _size),
        ("n_row_copies", _size),
        ("row_copies", _pointer),
        ("log_every", ctypes.c_int64),
        ("failed_entry", ctypes.c_int64),
        ("status", ctypes.c_int64),
        ("failed_call", ctypes.c_int),
    ]


class CompiledLoop:
    """A master's steps in C. Built from the master's per-component plans: ``inputs`` per
    component in order, ((input view, source view) pairs, (inputs, indices, source, indices)
    gathers); ``snapshots`` the Jacobi copies (empty for Gauss-Seidel)."""

    def __init__(
        self,
        run: Callable[..., int],
        order: list[Component],
        steps: list[NativeStep],
        inputs: list[tuple[tuple, tuple]],
        snapshots: Sequence[tuple[np.ndarray, np.ndarray]],
        jacobi: bool,
        h: float,
        components: dict[str, Component],
    ) -> None:
        self._run, self._steps = run, steps
        keep: list[object] = [steps]
        entries = (Entry * len(order))()
        for entry, step, (views, gathers) in zip(entries, steps, inputs, strict=True):
            copies = fmu_step.copy_array(views)
            gather_array = (Gather * max(1, len(gathers)))()
            for g, (dst, d, src, s) in zip(gather_array, gathers, strict=False):
                d = np.ascontiguousarray(d, dtype=np.intp)
                s = np.ascontiguousarray(s, dtype=np.intp)
                g.dst, g.dst_index, g.src, g.src_index, g.n = (
                    dst.ctypes.data,
                    d.ctypes.data,
                    src.ctypes.data,
                    s.ctypes.data,
                    len(d),
                )
                keep += [dst, d, src, s]
            entry.kind = step.kind
            entry.n_copies, entry.copies = len(views), ctypes.addressof(copies)
            entry.n_gathers, entry.gathers = len(gathers), ctypes.addressof(gather_array)
            if step.kind == NativeStep.FMU_PLAN:
                entry.fmu = step.address
            else:
                entry.kernel, entry.table = step.address, step.table
            keep += [copies, gather_array, views]
        snapshot_copies = fmu_step.copy_array(snapshots)
        order_with_outputs, spans, width = row_layout(components)
        row_copies = (RowCopy * max(1, len(spans)))(
            *[
                RowCopy(a, c.out_values.ctypes.data, b - a)
                for c, (a, b) in zip(order_with_outputs, spans, strict=True)
            ]
        )
        self.plan = MasterPlan(
            n_entries=len(order),
            entries=ctypes.addressof(entries),
            jacobi=int(jacobi),
            n_snapshots=len(snapshots) if jacobi else 0,
            snapshots=ctypes.addressof(snapshot_copies),
            h=h,
            width=width,
            n_row_copies=len(spans),
            row_copies=ctypes.addressof(row_copies),
            log_every=1,
        )
        self._pointer = ctypes.pointer(self.plan)
        self._keep = [*keep, entries, snapshot_copies, row_copies, snapshots]
        self._h = h

    def run(self, k0: int, k1: int, log: RowLog | None) -> None:
        """Steps k0 .. k1-1, logging each logged step's row into ``log``; a failing component
        raises its error (after the rows of the steps before it are handed to the log)."""
        plan, k = self.plan, k0
        while k < k1:
            if log is not None:
                rows, used = log.row_buffer()
                if rows.shape[1] != plan.width or not rows.flags.c_contiguous:
                    raise ValueError(
                        f"the log's row buffer is {rows.shape} ({'' if rows.flags.c_contiguous else 'not '}"
                        f"contiguous); the compiled loop writes contiguous rows of {plan.width}"
                    )
                plan.rows, plan.capacity, plan.used = rows.ctypes.data, len(rows), used
                plan.log_every = max(1, log.log_every)
            else:
                plan.rows = None
            k = self._run(self._pointer, k, k1)
            if log is not None:
                log.rows_filled(plan.used)
            if plan.failed_entry >= 0:
                step = self._steps[plan.failed_entry]
                step.failed(k * self._h, int(plan.status), int(plan.failed_call))


def compiled_loop(
    order: list[Component],
    inputs: list[tuple[tuple, tuple]],
    snapshots: Sequence[tuple[np.ndarray, np.ndarray]],
    jacobi: bool,
    h: float,
    components: dict[str, Component],
) -> CompiledLoop | None:
    """The compiled loop of these components, or None: one has no compiled step, there is no
    library (no C compiler), or ``WDPR_COSIM_PYTHON_MASTER=1``."""
    if os.environ.get(DISABLE, "") not in ("", "0"):
        return None
    steps = [c.native_step() for c in order]
    if any(s is None for s in steps):
        return None
    run = fmu_step.load_loop()
    if run is None:
        return None
    return CompiledLoop(
        run,
        order,
        [s for s in steps if s is not None],
        inputs,
        snapshots,
        jacobi,
        h,
        components,
    )
