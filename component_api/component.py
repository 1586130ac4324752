"""The interface of everything the master steps: signal blocks, FMUs, the PMAC adapter.

A component has named ``inputs`` and ``outputs`` and keeps value arrays ``in_values`` /
``out_values`` in that order for its whole life (the master compiles its links into views of
them once). The master calls ``initialize(t0)``, then ``advance(t, h)`` once a step, then
``terminate()``, also after a failure. A signal block's outputs after ``advance(t, h)`` are its
values at t (sampled, memory-less); an FMU's and the PMAC adapter's are at t + h.

The optional hooks have defaults here, so the master and the log ask every component the same
way instead of probing for attributes:

- ``geometry``: the geometry variant the component runs, for the 3D view (None: none);
- ``reserved_cpus``: cores the component has taken for itself (real-time runs), which the log
  writer and the live view keep off;
- ``run_report()``: what it reports of its run (real-time timing), logged as metadata;
- ``take_input_copies(copies)``: whether it makes the copies of the links that feed it itself
  (an FMU's compiled step does, just before its FMI calls);
- ``native_step()``: its step as compiled code (a ``NativeStep``), for the master's compiled
  loop, which steps a co-simulation without Python when every component has one (None: it
  has none, and the master steps in Python). Asked after ``initialize``.

``OPTIONS`` declares the scenario options a type takes (besides ``type``): a scenario that gives
a type an option it does not declare is refused before anything runs.
"""

from __future__ import annotations

from collections.abc import Callable, Set
from dataclasses import dataclass
from typing import ClassVar, NoReturn

import numpy as np

# the copies of the links that feed a component: (view of its in_values, view of a source's
# out_values) pairs of equal length
InputCopies = tuple[tuple[np.ndarray, np.ndarray], ...]


def port_names(name: str, n: int = 6) -> list[str]:
    """``name[1]`` .. ``name[n]`` (FMI structured naming, 1-based as in the paper)."""
    return [f"{name}[{i}]" for i in range(1, n + 1)]


@dataclass(frozen=True)
class NativeStep:
    """A component's step as compiled code (orchestrator/cosim/master_loop.c calls it):

    - ``FMU_PLAN``: ``address`` is an fmu_step.c StepPlan of the component's FMU, which the loop
      steps with fmu_step (the plan makes the component's input copies itself);
    - ``KERNEL``: ``address`` is a C function ``int64 step(int64 *table, double t, double h)``
      (fmu_runtime.native's signature) that returns 1 when it stepped, ``table`` its argument
      table's address.

    ``keep`` holds what the addresses point into, for as long as the step may be called.
    ``failed(t, status, detail)`` is called when the step at t failed (``status`` what the code
    returned, ``detail`` an FMU's failed CALL_): it raises the error the component's Python
    ``advance`` would have raised."""

    FMU_PLAN = 0
    KERNEL = 1

    kind: int
    address: int
    table: int
    keep: object
    failed: Callable[[float, int, int], NoReturn]


class Component:
    """Base of every component type (see the module docstring)."""

    kind: ClassVar[str] = "component"
    OPTIONS: ClassVar[frozenset[str]] = frozenset()

    name: str
    inputs: list[str]
    outputs: list[str]
    in_values: np.ndarray
    out_values: np.ndarray
    geometry: str | None = None
    reserved_cpus: Set[int] = frozenset()

    def initialize(self, start_time_s: float) -> None:
        raise NotImplementedError

    def advance(self, t: float, h: float) -> None:
        raise NotImplementedError

    def terminate(self) -> None:
        """Release what the component holds; called once, also after a failure."""

    def run_report(self) -> dict[str, str] | None:
        """What the component reports of its run, logged as ``component.<name>``; None: nothing."""
        return None

    def take_input_copies(self, copies: InputCopies) -> bool:
        """Whether the component makes these copies itself at the start of each advance (the
        master then does not); the default leaves them to the master."""
        return False

    def native_step(self) -> NativeStep | None:
        """The component's step as compiled code, or None (the default): see NativeStep."""
        return None
