"""The FMI 2.0 co-simulation life cycle of an instance, as the slave base tracks it."""

from __future__ import annotations

from enum import StrEnum


class Phase(StrEnum):
    instantiated = "instantiated"
    initialization = "initialization mode"
    stepping = "step complete"
    terminated = "terminated"


# the phases a state can be taken in (fmi2GetFMUstate is refused before initialisation)
STATE_PHASES = frozenset({Phase.initialization.value, Phase.stepping.value, Phase.terminated.value})
