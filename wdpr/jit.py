"""The one switch between compiled and plain-Python kernels.

Kernels are written once in the subset of Python and numpy that numba compiles. Setting the
environment variable ``NUMBA_DISABLE_JIT=1`` runs the very same code uncompiled (slow, but easy
to step through in a debugger).
"""

from __future__ import annotations

from numba import njit

kernel = njit(cache=True, fastmath=False, nogil=True)
# Small helpers called from the hot right-hand sides: inlined at numba IR level, which lets LLVM
# drop the array-view bookkeeping of slices passed between them.
inline_kernel = njit(cache=True, fastmath=False, nogil=True, inline="always")
