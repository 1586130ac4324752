"""A slave's doStep as compiled code that the C layer calls without Python (pyfmi2_step.c).

A slave whose step is a compiled kernel of arrays offers, in the stepping phase, a *step plan*:
the address of a C function ``int64 step(int64 *table, double t, double h)`` compiled by numba
(``numba.cfunc``), and the table that function reads its arguments from. The C layer then serves
fmi2DoStep itself: no GIL, no Python objects, no argument conversion. The step function returns

- ``DONE`` (1): the step is complete; the C layer advances the clock;
- ``FINISH_IN_PYTHON`` (2): the kernel ran, but what follows needs Python (a warning to log, an
  error to describe): the C layer calls the slave's ``finish_native_step``, which does that and
  advances the clock, or raises and leaves it;
- 0: the compiled code raised (numba's C wrappers print the exception and return 0); the C layer
  reports fmi2Error.

The table is int64 words: ``table[0]`` the number of slots, then per slot three words
``[address, n0, n1]``. A slot is an array (its data address and shape) or a scalar (a float64
array of one element). The table owns nothing: :class:`ArgumentTable` keeps every array it
points into alive, and the C layer holds the table object for as long as it uses the plan.
Packing (Python) and unpacking (the step function) must agree slot by slot; the
``*_at`` readers below give them one place, and tests/conformance/test_native_step.py checks
each pair against the other.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

import numpy as np
from numba import carray, types
from numba import config as _numba_config
from numba.extending import intrinsic

from wdpr.jit import inline_kernel, key_kernel_cache_on
from wdpr.model import PlantModel

key_kernel_cache_on(__file__)  # its helpers are compiled into the FMUs' cached step functions

DONE = 1
FINISH_IN_PYTHON = 2
STEP_SIGNATURE = types.int64(types.CPointer(types.int64), types.float64, types.float64)
# The table a compiled step reads its arguments from, as it arrives: an int64* (numba's
# CPointer). It has no Python type a checker could follow, so it is Any, here only.
ArgumentPointer = Any
# numba sets its settings as module attributes at import and declares none of them
config: Any = _numba_config
PYTHON_STEP_ENV = "WDPR_FMU_PYTHON_STEP"  # "1": every doStep through Python (to debug or compare)


def compiled_address(step: Any) -> int:
    """The address of a compiled step (a numba cfunc: numba declares ``address`` optional)."""
    return int(step.address)


def native_steps_enabled() -> bool:
    """False under NUMBA_DISABLE_JIT (nothing is compiled) or with WDPR_FMU_PYTHON_STEP=1."""
    return not config.DISABLE_JIT and os.environ.get(PYTHON_STEP_ENV, "") != "1"


class ArgumentTable:
    """The int64 words a compiled step reads its arguments from (see the module docstring)."""

    def __init__(self) -> None:
        self._slots: list[tuple[int, int, int]] = []
        self._keep: list[np.ndarray] = []
        self.words: np.ndarray | None = None

    def add(self, value: Any) -> int:
        """One slot for a contiguous float64, int64 or uint8 array of 1 or 2 dimensions, or for a
        float or bool (kept as a one-element float64 array). Returns its index. (Read-only arrays
        are allowed: the model's are, and compiled code never writes into them.)"""
        if isinstance(value, (bool, int, float, np.bool_, np.floating)):
            value = np.array([float(value)])
        if not (
            isinstance(value, np.ndarray)
            and value.dtype in (np.float64, np.int64, np.uint8)
            and value.ndim in (1, 2)
            and value.flags.c_contiguous
        ):
            raise ValueError(
                f"argument table slot {len(self._slots)}: needs a float, a bool or a contiguous "
                f"float64/int64/uint8 array of 1 or 2 dimensions, got {type(value).__name__} "
                f"{getattr(value, 'dtype', '')} {getattr(value, 'shape', '')}"
            )
        self._keep.append(value)
        shape = value.shape if value.ndim == 2 else (value.shape[0], 1)
        self._slots.append((value.ctypes.data, *shape))
        self.words = None
        return len(self._slots) - 1

    def add_all(self, values: Sequence[Any]) -> int:
        """A slot per field of a NamedTuple (or item of a sequence), in order; returns the first."""
        first = len(self._slots)
        for v in values:
            self.add(v)
        return first

    def finish(self) -> np.ndarray:
        """The table's words (made once; adding a slot afterwards makes them again)."""
        if self.words is None:
            self.words = np.array(
                [len(self._slots), *(w for slot in self._slots for w in slot)], dtype=np.int64
            )
        return self.words

    @property
    def address(self) -> int:
        return self.finish().ctypes.data


def _pointer_intrinsic(item: Any) -> Any:
    pointer = types.CPointer(item)

    @intrinsic
    def at(typingctx: Any, address: Any) -> Any:
        def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
            return builder.inttoptr(args[0], context.get_value_type(pointer))

        return pointer(types.int64), codegen

    return at


_float64_at = _pointer_intrinsic(types.float64)
_int64_at = _pointer_intrinsic(types.int64)
_uint8_at = _pointer_intrinsic(types.uint8)


@intrinsic
def _read_only(typingctx: Any, array: Any) -> Any:
    """The same array typed read-only (the data model is the same), so that a model rebuilt
    here has the type of the Python one, whose geometry is read-only, and the kernels compiled
    for that are reused rather than compiled again."""

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        return args[0]

    return array.copy(readonly=True)(array), codegen


@inline_kernel
def vector_at(table: ArgumentPointer, k: int) -> np.ndarray:
    """Slot k as a float64 vector."""
    return carray(_float64_at(table[1 + 3 * k]), (table[2 + 3 * k],))


@inline_kernel
def matrix_at(table: ArgumentPointer, k: int) -> np.ndarray:
    """Slot k as a float64 matrix."""
    return carray(_float64_at(table[1 + 3 * k]), (table[2 + 3 * k], table[3 + 3 * k]))


@inline_kernel
def integers_at(table: ArgumentPointer, k: int) -> np.ndarray:
    """Slot k as an int64 vector."""
    return carray(_int64_at(table[1 + 3 * k]), (table[2 + 3 * k],))


@inline_kernel
def bytes_at(table: ArgumentPointer, k: int) -> np.ndarray:
    """Slot k as a uint8 vector (numpy bool arrays, viewed as uint8)."""
    return carray(_uint8_at(table[1 + 3 * k]), (table[2 + 3 * k],))


@inline_kernel
def scalar_at(table: ArgumentPointer, k: int) -> float:
    """Slot k (a one-element float64 array) as its float."""
    return _float64_at(table[1 + 3 * k])[0]


@inline_kernel
def flag_at(table: ArgumentPointer, k: int) -> bool:
    """Slot k (a one-element float64 array, from a bool) as a bool."""
    return _float64_at(table[1 + 3 * k])[0] != 0.0


@inline_kernel
def plant_model_at(table: ArgumentPointer, k: int) -> PlantModel:
    """The PlantModel packed by ``add_all(model)`` from slot k (its ten fields in order)."""
    return PlantModel(
        # an intrinsic is called without its typing context, which the checker cannot know
        _read_only(matrix_at(table, k)),  # type: ignore[call-arg]
        _read_only(matrix_at(table, k + 1)),  # type: ignore[call-arg]
        scalar_at(table, k + 2),
        vector_at(table, k + 3),
        vector_at(table, k + 4),
        vector_at(table, k + 5),
        scalar_at(table, k + 6),
        scalar_at(table, k + 7),
        scalar_at(table, k + 8),
        scalar_at(table, k + 9),
    )
