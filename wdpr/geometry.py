"""Robot geometry as data: named variants in ``data/geometry/<name>.toml``.

A variant lists, for each wire i, the frame point B_i (where the wire leaves its pulley; world
axes, z up, metres) and the platform point P_i (where it is tied to the end effector; body axes,
origin at the end effector's centre of mass, metres).
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from wdpr.errors import ParameterError
from wdpr.validation import check_point

GEOMETRY_DIR = Path(__file__).parent / "data" / "geometry"
FRAME_POINT_LIMIT_M = 10.0
PLATFORM_POINT_LIMIT_M = 1.0
MIN_WIRES = 7  # 6 DOF need at least 7 wires pulling to hold any wrench with positive tensions


@dataclass(frozen=True)
class Geometry:
    """Frame and platform attachment points of every wire; arrays are read-only."""

    name: str
    description: str
    source: str
    frame_points_m: np.ndarray  # (m, 3) B_i, world axes
    platform_points_m: np.ndarray  # (m, 3) P_i, body axes

    @property
    def n_wires(self) -> int:
        return int(self.frame_points_m.shape[0])


def available_geometries() -> list[str]:
    """Names of the packaged geometry variants."""
    return sorted(p.stem for p in GEOMETRY_DIR.glob("*.toml"))


def load_geometry(name_or_path: str | Path) -> Geometry:
    """Load a packaged variant by name (``"table1"``) or any geometry file by path."""
    text = str(name_or_path)
    shown = repr(text) if len(text) <= 80 else f"{text[:40]!r}... ({len(text)} characters)"
    path = Path(name_or_path)
    if path.suffix != ".toml":
        path = GEOMETRY_DIR / f"{name_or_path}.toml"
        try:
            exists = path.is_file()
        except OSError:  # a name no file can have (too long, say)
            exists = False
        if not exists:
            raise ParameterError(
                [f"geometry {shown} is unknown; available: {available_geometries()}"]
            )
    try:
        raw = tomllib.loads(path.read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        where = path if len(str(path)) <= 200 else shown
        raise ParameterError([f"{where}: cannot read geometry file: {exc}"]) from exc
    return geometry_from_dict(raw, str(path))


def geometry_from_dict(raw: dict, origin: str) -> Geometry:
    problems: list[str] = []
    for key in ("name", "description", "source"):
        if not isinstance(raw.get(key), str) or not raw[key].strip():
            problems.append(f"{origin}: {key} must be a non-empty string")
    unknown = sorted(set(raw) - {"name", "description", "source", "wire"})
    if unknown:
        problems.append(f"{origin}: unknown keys {unknown}")
    wires = raw.get("wire")
    if not isinstance(wires, list) or len(wires) < MIN_WIRES:
        count = len(wires) if isinstance(wires, list) else 0
        problems.append(f"{origin}: needs at least {MIN_WIRES} [[wire]] tables, found {count}")
        wires = wires if isinstance(wires, list) else []
    frame: list[list[float]] = []
    platform: list[list[float]] = []
    for i, wire in enumerate(wires, start=1):
        extra = sorted(set(wire) - {"frame_point_m", "platform_point_m"})
        if extra:
            problems.append(f"{origin}: wire {i}: unknown keys {extra}")
        for key, limit, out in (
            ("frame_point_m", FRAME_POINT_LIMIT_M, frame),
            ("platform_point_m", PLATFORM_POINT_LIMIT_M, platform),
        ):
            problem = check_point(f"{origin}: wire {i} {key}", wire.get(key), limit)
            if problem:
                problems.append(problem)
            else:
                out.append([float(c) for c in wire[key]])
    if problems:
        raise ParameterError(problems)
    frame_arr = np.array(frame, dtype=np.float64)
    platform_arr = np.array(platform, dtype=np.float64)
    frame_arr.setflags(write=False)
    platform_arr.setflags(write=False)
    return Geometry(raw["name"], raw["description"].strip(), raw["source"], frame_arr, platform_arr)
