"""Physical parameters of the WDPR, loaded from TOML and validated at load.

The file ``data/physical.toml`` gives every value as ``{ value = ..., source = "..." }`` where the
source is a document or the word "assumed" (see shared/paper/ERRATA.md). Loading checks every
field against its allowed range and reports all problems at once.
"""

from __future__ import annotations

import dataclasses
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from wdpr.errors import ParameterError
from wdpr.validation import Range

DATA_DIR = Path(__file__).parent / "data"
DEFAULT_PHYSICAL_FILE = DATA_DIR / "physical.toml"


def _p(low: float, high: float, unit: str, **kw: Any) -> Any:
    return field(metadata={"range": Range(low, high, unit, **kw)})


@dataclass(frozen=True)
class EndEffectorParams:
    """Rigid end effector (the aircraft model); inertia about its centre of mass, body axes."""

    mass_kg: float = _p(0.0, 1000.0, "kg", low_open=True)
    inertia_xx_kg_m2: float = _p(0.0, 100.0, "kg.m^2", low_open=True)
    inertia_yy_kg_m2: float = _p(0.0, 100.0, "kg.m^2", low_open=True)
    inertia_zz_kg_m2: float = _p(0.0, 100.0, "kg.m^2", low_open=True)


@dataclass(frozen=True)
class DriveParams:
    """One servo motor + ball screw per wire (all eight alike)."""

    motor_inertia_kg_m2: float = _p(0.0, 1.0, "kg.m^2", low_open=True)
    motor_damping_N_m_s_per_rad: float = _p(0.0, 10.0, "N.m.s/rad")
    screw_lead_m: float = _p(0.0, 0.1, "m", low_open=True)
    torque_limit_N_m: float = _p(0.0, 100.0, "N.m", low_open=True)
    rated_torque_N_m: float = _p(0.0, 100.0, "N.m", low_open=True)
    peak_torque_N_m: float = _p(0.0, 100.0, "N.m", low_open=True)
    encoder_counts_per_rev: int = _p(1, 2**32, "counts/rev", integer=True)


@dataclass(frozen=True)
class WireParams:
    """Steel wires: axial stiffness EA (k = EA / rest length) and a viscous stretch damping."""

    axial_stiffness_EA_N: float = _p(0.0, 1e9, "N", low_open=True)
    damping_N_s_per_m: float = _p(0.0, 1e6, "N.s/m")
    tension_min_N: float = _p(0.0, 1e5, "N")
    tension_max_N: float = _p(0.0, 1e6, "N", low_open=True)


@dataclass(frozen=True)
class EnvironmentParams:
    gravity_m_per_s2: float = _p(0.0, 100.0, "m/s^2")


@dataclass(frozen=True)
class IntegrationParams:
    """Largest fixed RK4 sub-steps of the elastic and rigid models (see wdpr.integrate)."""

    elastic_substep_s: float = _p(0.0, 0.01, "s", low_open=True)
    rigid_substep_s: float = _p(0.0, 0.01, "s", low_open=True)


@dataclass(frozen=True)
class PhysicalParams:
    end_effector: EndEffectorParams
    drive: DriveParams
    wire: WireParams
    environment: EnvironmentParams
    integration: IntegrationParams
    sources: Mapping[str, str] = field(default_factory=dict, compare=False, repr=False)

    @property
    def screw_mu_m_per_rad(self) -> float:
        """Ball-screw transmission mu = lead / (2 pi): wire travel per motor radian."""
        import math

        return self.drive.screw_lead_m / (2.0 * math.pi)


_SECTIONS: dict[str, type] = {
    "end_effector": EndEffectorParams,
    "drive": DriveParams,
    "wire": WireParams,
    "environment": EnvironmentParams,
    "integration": IntegrationParams,
}


def _build(raw: Mapping[str, Any], origin: str) -> PhysicalParams:
    problems: list[str] = []
    sections: dict[str, Any] = {}
    sources: dict[str, str] = {}
    for unknown in sorted(set(raw) - set(_SECTIONS)):
        problems.append(f"{origin}: unknown section [{unknown}]; known: {sorted(_SECTIONS)}")
    for name, cls in _SECTIONS.items():
        table = raw.get(name)
        if not isinstance(table, Mapping):
            problems.append(f"{origin}: missing section [{name}]")
            continue
        fields = {f.name: f for f in dataclasses.fields(cls)}
        for unknown in sorted(set(table) - set(fields)):
            problems.append(f"{origin}: unknown key {name}.{unknown}; known: {sorted(fields)}")
        values: dict[str, Any] = {}
        for key, f in fields.items():
            where = f"{origin}: {name}.{key}"
            entry = table.get(key)
            if entry is None:
                problems.append(f"{where} is missing; allowed {f.metadata['range'].describe()}")
                continue
            value: Any
            if isinstance(entry, Mapping):
                value, source = entry.get("value"), entry.get("source")
                if not isinstance(source, str) or not source.strip():
                    problems.append(f"{where} has no source (a document, or the word 'assumed')")
                else:
                    sources[f"{name}.{key}"] = source
            else:
                value = entry
            problem = f.metadata["range"].problem(where, value)
            if problem:
                problems.append(problem)
                continue
            values[key] = int(value) if f.metadata["range"].integer else float(value)
        if len(values) == len(fields):
            sections[name] = cls(**values)
    if "wire" in sections:
        w = sections["wire"]
        if w.tension_min_N >= w.tension_max_N:
            problems.append(
                f"{origin}: wire.tension_min_N = {w.tension_min_N} must be below "
                f"wire.tension_max_N = {w.tension_max_N}"
            )
    if problems:
        raise ParameterError(problems)
    return PhysicalParams(**sections, sources=sources)


def load_physical_params(path: str | Path | None = None) -> PhysicalParams:
    """Load and validate physical parameters from ``path`` (default: the packaged file)."""
    path = Path(path) if path is not None else DEFAULT_PHYSICAL_FILE
    try:
        raw = tomllib.loads(path.read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ParameterError([f"{path}: cannot read parameter file: {exc}"]) from exc
    return _build(raw, str(path))


def with_overrides(params: PhysicalParams, overrides: Mapping[str, float]) -> PhysicalParams:
    """A copy of ``params`` with dotted keys (``"end_effector.mass_kg"``) replaced, re-validated."""
    raw: dict[str, dict[str, Any]] = {
        name: dataclasses.asdict(getattr(params, name)) for name in _SECTIONS
    }
    problems = []
    for dotted, value in overrides.items():
        section, _, key = dotted.partition(".")
        if section not in raw or key not in raw[section]:
            known = [f"{s}.{k}" for s in raw for k in raw[s]]
            problems.append(f"override {dotted!r} is not a parameter; known: {known}")
            continue
        raw[section][key] = value
    if problems:
        raise ParameterError(problems)
    built = _build(raw, "overrides")
    return dataclasses.replace(built, sources=params.sources)
