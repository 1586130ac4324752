"""The one switch between compiled and plain-Python kernels, and direct calls into them.

Kernels are written once in the subset of Python and numpy that numba compiles. Setting the
environment variable ``NUMBA_DISABLE_JIT=1`` runs the very same code uncompiled (slow, but easy
to step through in a debugger).
"""

from __future__ import annotations

from typing import Callable

from numba import njit, typeof

kernel = njit(cache=True, fastmath=False, nogil=True)
# Small helpers called from the hot right-hand sides: inlined at numba IR level, which lets LLVM
# drop the array-view bookkeeping of slices passed between them.
inline_kernel = njit(cache=True, fastmath=False, nogil=True, inline="always")


def specialized(fn: Callable, *args) -> Callable:
    """``fn``'s compiled entry point for the types of ``args``, called without numba's dispatch.

    The dispatcher works out the argument types on every call; for NamedTuple arguments (the
    model, the controller gains) it cannot fingerprint them and takes its slow path: 1.6 us for
    a PlantModel, 3.4 us for gains and model together, against 0.6 us through the entry point.
    The entry point converts its arguments to the compiled types without checking array
    dimensions or layout, so a caller must keep passing arguments of exactly the types given
    here: the same arrays (or arrays of the same dtype, dimensions and layout), floats, bools.
    Under ``NUMBA_DISABLE_JIT=1`` this is ``fn`` itself.
    """
    compile_for = getattr(fn, "compile", None)
    if compile_for is None:
        return fn
    return compile_for(tuple(typeof(a) for a in args))
