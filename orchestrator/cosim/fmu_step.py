"""The master's compiled code: the step of an FMU (``fmu_step.c``: its FMI calls of one
co-simulation step in one call) and the master's loop over many steps (``master_loop.c``, whose
plan is orchestrator/cosim/master_loop.py). Both are one library, compiled on first use with the
system C compiler against the FMI 2.0 headers that FMPy ships, into
``$XDG_CACHE_HOME/wdpr-cosim/fmu_step/<digest>/`` (a digest of the sources, the headers and the
compiler), so every later process loads it at once. Without a compiler (or with
``WDPR_COSIM_PYTHON_FMU_CALLS=1``) there is none, and the master makes the same calls through
ctypes, one step at a time.

Written by hand, in C, because it is what calls the FMUs' C functions between two Python calls:
no library offers an FMI 2.0 stepping loop that takes numba kernels and a log buffer beside FMUs.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
from collections.abc import Callable, Sequence
from functools import lru_cache
from pathlib import Path

import fmpy
import numpy as np

from fmu_runtime.extract import user_cache_dir

SOURCES = tuple(
    Path(__file__).with_name(name) for name in ("fmu_step.c", "master_loop.c", "fmu_step.h")
)
HEADERS = Path(fmpy.__file__).parent / "c-code"
# the CALL_ codes of fmu_step.c
CALLS = ("fmi2SetReal", "fmi2DoStep", "fmi2GetReal", "fmi2GetInteger", "fmi2GetBoolean")
DISABLE = "WDPR_COSIM_PYTHON_FMU_CALLS"


class Outputs(ctypes.Structure):
    _fields_ = [
        ("n", ctypes.c_size_t),
        ("vr", ctypes.c_void_p),
        ("buffer", ctypes.c_void_p),
        ("position", ctypes.c_void_p),
    ]


class Copy(ctypes.Structure):
    _fields_ = [("dst", ctypes.c_void_p), ("src", ctypes.c_void_p), ("n", ctypes.c_size_t)]


def copies_as_one_run(dst: np.ndarray, src: np.ndarray) -> bool:
    """Whether C can copy ``src`` into ``dst`` as one run of doubles (a Copy)."""
    return (
        dst.dtype == src.dtype == np.float64
        and dst.shape == src.shape
        and dst.ndim == 1
        and dst.flags.c_contiguous
        and src.flags.c_contiguous
    )


def described(array: np.ndarray) -> str:
    """An array as a copy's error message names it: its dtype, shape, and whether strided."""
    return f"{array.dtype} {array.shape}{'' if array.flags.c_contiguous else ' strided'}"


def copy_array(pairs: Sequence[tuple[np.ndarray, np.ndarray]]) -> ctypes.Array:
    """(destination, source) pairs as a C array of Copies (at least one element: C takes its
    address even when there is none); each pair must pass :func:`copies_as_one_run`."""
    for dst, src in pairs:
        if not copies_as_one_run(dst, src):
            raise ValueError(
                "a compiled copy needs two contiguous float64 runs of one length; "
                f"got {described(dst)} from {described(src)}"
            )
    return (Copy * max(1, len(pairs)))(
        *[Copy(dst.ctypes.data, src.ctypes.data, dst.size) for dst, src in pairs]
    )


class StepPlan(ctypes.Structure):
    """fmu_step.c's StepPlan: the FMU's functions and instance, and where every value is."""

    _fields_ = [
        ("set_real", ctypes.c_void_p),
        ("do_step", ctypes.c_void_p),
        ("get_real", ctypes.c_void_p),
        ("get_integer", ctypes.c_void_p),
        ("get_boolean", ctypes.c_void_p),
        ("component", ctypes.c_void_p),
        ("n_inputs", ctypes.c_size_t),
        ("input_vr", ctypes.c_void_p),
        ("inputs", ctypes.c_void_p),
        ("n_copies", ctypes.c_size_t),
        ("copies", ctypes.c_void_p),
        ("real", Outputs),
        ("integer", Outputs),
        ("boolean", Outputs),
        ("out_values", ctypes.c_void_p),
        ("t", ctypes.c_double),
        ("h", ctypes.c_double),
        ("failed", ctypes.c_int),
    ]


def _cache_root() -> Path:
    try:
        return user_cache_dir("fmu_step")
    except (KeyError, RuntimeError):  # no home folder
        return Path(tempfile.gettempdir()) / "wdpr-cosim-fmu_step"


def _compiler() -> str | None:
    return os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")


@lru_cache(maxsize=1)
def library() -> ctypes.CDLL | None:
    """The compiled library, or None (no compiler, the build failed, or disabled)."""
    if os.environ.get(DISABLE, "") not in ("", "0"):
        return None
    cc = _compiler()
    if cc is None:
        return None
    path = library_path(cc)
    # a library that does not load (cut short by a crash) is built again, once
    for attempt in range(2):
        if (attempt or not path.exists()) and not _compile(cc, path):
            return None
        try:
            loaded = ctypes.CDLL(str(path))
        except OSError:
            continue
        if not all(hasattr(loaded, name) for name in ("fmu_step", "master_run")):
            continue  # a library without our functions: not ours
        _loaded.append(loaded)
        return loaded
    return None


def _function_address(name: str) -> int | None:
    lib = library()
    return None if lib is None else ctypes.cast(getattr(lib, name), ctypes.c_void_p).value


@lru_cache(maxsize=1)
def load() -> Callable[..., int] | None:
    """``fmu_step(StepPlan*) -> status``, called with a pointer to a StepPlan (a lean ctypes
    function: nothing is converted), or None (no compiler, the build failed, or disabled)."""
    address = _function_address("fmu_step")
    return None if address is None else ctypes.CFUNCTYPE(ctypes.c_int)(address)


@lru_cache(maxsize=1)
def load_loop() -> Callable[..., int] | None:
    """``master_run(MasterPlan*, k0, k1) -> the step to go on from`` (see master_loop.c), or
    None. It releases the GIL while it runs, as every ctypes call of a C function does."""
    address = _function_address("master_run")
    if address is None:
        return None
    return ctypes.CFUNCTYPE(ctypes.c_int64, ctypes.c_void_p, ctypes.c_int64, ctypes.c_int64)(
        address
    )


def library_path(cc: str) -> Path:
    """Where the library built by ``cc`` is cached: named by a digest of its inputs."""
    digest = hashlib.sha256(
        b"".join(source.read_bytes() for source in SOURCES)
        + (HEADERS / "fmi2FunctionTypes.h").read_bytes()
        + (HEADERS / "fmi2TypesPlatform.h").read_bytes()
        + cc.encode()
    ).hexdigest()[:16]
    return _cache_root() / digest / "fmu_step.so"


def _compile(cc: str, library: Path) -> bool:
    """Build the library into ``library`` (atomically: a process compiling beside this one
    loads either's); whether that worked."""
    try:
        library.parent.mkdir(parents=True, exist_ok=True)
        partial = library.with_suffix(f".{os.getpid()}.part")
        result = subprocess.run(
            [
                cc,
                "-O2",
                "-shared",
                "-fPIC",
                "-Wall",
                "-Wextra",
                "-Werror",
                f"-I{HEADERS}",
                "-o",
                str(partial),
                *(str(source) for source in SOURCES if source.suffix == ".c"),
            ],
            capture_output=True,
            text=True,
            timeout=120,
        )
        if result.returncode != 0:
            return False
        os.replace(partial, library)
        return True
    except (OSError, subprocess.SubprocessError):
        return False


_loaded: list[ctypes.CDLL] = []  # the library stays loaded while its function may be called
