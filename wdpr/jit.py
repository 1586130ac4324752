"""The one switch between compiled and plain-Python kernels, where their compiled code is
cached, and direct calls into them.

Kernels are written once in the subset of Python and numpy that numba compiles. Setting the
environment variable ``NUMBA_DISABLE_JIT=1`` runs the very same code uncompiled (slow, but easy
to step through in a debugger).

The cache. numba checks a cached function against its own source file only, not against the
kernels it calls: after an edit of ``dynamics_elastic.py``, a cached caller in another file
would keep running the old right-hand side. So the compiled code of every kernel is cached in
a folder named by a digest of all the kernel sources (this package's, and those that other
packages add with :func:`key_kernel_cache_on` before defining theirs), under
``$XDG_CACHE_HOME/wdpr-cosim/numba/`` or, if set, under ``$NUMBA_CACHE_DIR``. An edit of any
of them starts a fresh cache; the first run after it compiles again. (This is numba's one
cache setting, so kernels of other packages compiled later in the same process go there too.)

Inside that folder, numba would file each source's compiled code under a name made from the
source's folder path, and take a cached entry as current only if the source's modification
time and size are those it was compiled from. An FMU unpacked into a fresh folder (as every
external importer does, into a temporary folder of its own) therefore compiled every kernel
again, 27-55 s on each run. :class:`ContentKeyedLocator` files the code under the source's
file name and a digest of its content, and takes the content's digest as its stamp: the same
sources, from any folder, reuse the same compiled code; different sources never do. It goes
first in numba's list of cache locators (``numba.core.caching.CacheImpl._locator_classes``:
the extension point numba has for where a cache lives, not a public API; checked at import,
and without it numba's own locators stay in use) and serves only the kernels cached in this
module's folder.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

from numba import config as _numba_config
from numba import njit, typeof
from numba.core import caching

_KEY_SOURCES: list[Path] = sorted(Path(__file__).resolve().parent.glob("*.py"))
_USER_CACHE_DIR = os.environ.get("NUMBA_CACHE_DIR", "")


# numba sets its settings as module attributes at import and declares none of them
config: Any = _numba_config


def sources_digest(paths: list[Path]) -> str:
    """Digest of the files' names and contents (16 hex digits)."""
    digest = hashlib.sha256()
    for path in paths:
        digest.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()[:16]


def kernel_cache_dir() -> Path | None:
    """Where the kernels compiled from now on are cached (see the module docstring); None when
    this process has no home folder to put it in (numba then caches beside the sources)."""
    if _USER_CACHE_DIR:
        return Path(_USER_CACHE_DIR) / f"wdpr-{sources_digest(_KEY_SOURCES)}"
    try:
        base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    except (KeyError, RuntimeError):  # no HOME and no password entry, as in some FMU importers
        return None
    return base / "wdpr-cosim" / "numba" / sources_digest(_KEY_SOURCES)


def key_kernel_cache_on(*paths: str | Path) -> None:
    """Make the cache of every kernel compiled from now on depend on these source files too: a
    module whose helpers are compiled into cached functions of other files calls this before
    defining them. (numba falls back to caching beside the sources if the folder cannot be
    written.)"""
    for path in (Path(p).resolve() for p in paths):
        if path not in _KEY_SOURCES:
            _KEY_SOURCES.append(path)
    folder = kernel_cache_dir()
    if folder is not None:
        config.CACHE_DIR = str(folder)


def _content_digest(path: str) -> str:
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()[:20]


class ContentKeyedLocator(caching.UserProvidedCacheLocator):
    """numba's locator for a user-provided cache folder, keyed by the source's content instead
    of its path and modification time (see the module docstring)."""

    def __init__(self, py_func: Callable[..., Any], py_file: str) -> None:
        super().__init__(py_func, py_file)
        self._digest = _content_digest(py_file)
        self._cache_path = os.path.join(config.CACHE_DIR, f"{Path(py_file).stem}_{self._digest}")

    def get_source_stamp(self) -> str:
        return self._digest

    @classmethod
    def from_function(cls, py_func: Callable[..., Any], py_file: str) -> ContentKeyedLocator | None:
        folder = kernel_cache_dir()
        # another package's cache setting: numba's own rules
        if folder is None or str(folder) != config.CACHE_DIR:
            return None
        return super().from_function(py_func, py_file)


_LOCATORS = getattr(getattr(caching, "CacheImpl", None), "_locator_classes", None)
if isinstance(_LOCATORS, list) and ContentKeyedLocator not in _LOCATORS:
    _LOCATORS.insert(0, ContentKeyedLocator)

key_kernel_cache_on()

kernel = njit(cache=True, fastmath=False, nogil=True)
# Small helpers called from the hot right-hand sides: inlined at numba IR level, which lets LLVM
# drop the array-view bookkeeping of slices passed between them.
inline_kernel = njit(cache=True, fastmath=False, nogil=True, inline="always")


def specialized(fn: Callable, *args: Any) -> Callable:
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
