"""FMU variables as data: one table per FMU drives registration, storage and checks."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from enum import StrEnum
from typing import Any

import numpy as np


class Causality(StrEnum):
    parameter = "parameter"
    input = "input"
    output = "output"


class VarType(StrEnum):
    real = "Real"
    integer = "Integer"
    boolean = "Boolean"
    string = "String"


# the numpy dtype each numeric type's values are kept in (Strings are a list)
NUMPY_TYPES = {VarType.real: np.float64, VarType.integer: np.int64, VarType.boolean: np.bool_}


@dataclass(frozen=True)
class Var:
    """One scalar FMI variable. ``min``/``max`` bound what an importer may set; ``choices``
    lists the values a String parameter takes (the model description carries them as a vendor
    annotation, so an importer that knows it checks a value before it initialises the FMU)."""

    name: str
    causality: Causality
    type: VarType = VarType.real
    start: float | int | bool | str | None = None
    unit: str | None = None
    description: str = ""
    min: float | None = None
    max: float | None = None
    choices: tuple[str, ...] | None = None


def vector(
    name: str,
    size: int,
    causality: Causality,
    start: float | None = 0.0,
    unit: str | None = None,
    description: str = "",
    starts: list[float] | None = None,
    **kw: Any,
) -> list[Var]:
    """``name[1]`` .. ``name[size]`` (FMI structured naming, 1-based as in the paper)."""
    return [
        Var(
            f"{name}[{i + 1}]",
            causality,
            start=starts[i] if starts is not None else start,
            unit=unit,
            description=f"{description} ({i + 1} of {size})" if description else "",
            **kw,
        )
        for i in range(size)
    ]


AXES = "x, y, z, roll, pitch, yaw"
POSE_UNITS = ["m", "m", "m", "rad", "rad", "rad"]
RATE_UNITS = ["m/s", "m/s", "m/s", "rad/s", "rad/s", "rad/s"]
ACCEL_UNITS = ["m/s2", "m/s2", "m/s2", "rad/s2", "rad/s2", "rad/s2"]
WRENCH_UNITS = ["N", "N", "N", "N.m", "N.m", "N.m"]


def axes(
    name: str,
    causality: Causality,
    units: list[str],
    description: str,
    starts: Sequence[float] | np.ndarray | None = None,
    **kw: Any,
) -> list[Var]:
    """``name[1..6]`` over the pose axes (x, y, z, roll, pitch, yaw), each with its own unit."""
    return [
        Var(
            f"{name}[{i + 1}]",
            causality,
            start=None if starts is None else float(starts[i]),
            unit=units[i],
            description=f"{description}, axis {i + 1} ({AXES})",
            **kw,
        )
        for i in range(6)
    ]
