"""The component types a scenario can name, each with the class that implements it.

Classes are imported when a scenario names their type: the PMAC adapter brings the PMAC client
library, which a scenario without one does not need.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from component_api.component import Component

COMPONENT_TYPES = ("fmu", "trajectory", "disturbance", "pmac")


def component_class(kind: str) -> type[Component]:
    """The class of component type ``kind`` (one of COMPONENT_TYPES)."""
    if kind == "fmu":
        from orchestrator.cosim.fmu_component import FmuComponent

        return FmuComponent
    if kind == "trajectory":
        from orchestrator.cosim.blocks import TrajectoryBlock

        return TrajectoryBlock
    if kind == "disturbance":
        from orchestrator.cosim.blocks import DisturbanceBlock

        return DisturbanceBlock
    if kind == "pmac":
        from hw_adapter.adapter import PmacAdapter

        return PmacAdapter
    raise ValueError(f"component type {kind!r} is not one of {COMPONENT_TYPES}")


def allowed_keys(kind: str) -> frozenset[str]:
    """The keys a component table of type ``kind`` may hold: ``type`` and its declared OPTIONS."""
    return frozenset({"type"}) | component_class(kind).OPTIONS
