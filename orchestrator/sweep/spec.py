"""Sweep files as data: a base scenario, a grid and/or random samples over any of its keys.

    name = "robustness"
    scenario = "paper-6dof"              # packaged name, or a .toml path relative to this file
    variant = "rbf_pd"                   # optional: one variant of the base scenario
    metric = "claims.pose_relative_error.measured"   # best / worst runs by this column

    [set]                                # fixed for every run
    stop_time_s = 2.0

    [grid]                               # cartesian product of the listed values
    "components.controller.parameters.gamma" = [100.0, 300.0]
    variant = ["pd", "rbf_pd"]           # the variant itself may be swept

    [scales.Kd_scale]                    # a name that scales several keys at once (sweep it by name)
    keys = ["components.controller.parameters.Kd[1]", "components.controller.parameters.Kd[2]"]
    base = [150.0, 1900.0]               # the value of each key at scale 1

    [cases]                              # named sets of values, one run each (a reading study)
    default = {}
    "moments at 0.1" = { "components.disturbance.moment_scale" = 0.1 }

    [samples]                            # n random draws, reproducible from the seed
    n = 200
    seed = 1
    [samples.parameters."components.plant.parameters.mass_kg"]
    distribution = "uniform"             # uniform (low, high), normal (mean, std), log-uniform (low, high)
    low = 1.2
    high = 1.8

A key is a dotted path into the scenario: a top-level key (``step_s``), a component option
(``components.disturbance.moment_scale``) or an FMU parameter
(``components.plant.parameters.mass_kg``). Grid points, cases and samples combine: every grid
point is run with every case and every sample. A case's name is the column ``case``. Every
run is checked before any starts (orchestrator.sweep.checks); a problem names the file, the
key, its value and what is allowed.
"""

from __future__ import annotations

import itertools
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from wdpr.errors import WdprError

TOP_KEYS = {
    "name",
    "description",
    "scenario",
    "variant",
    "metric",
    "set",
    "grid",
    "cases",
    "samples",
    "scales",
}
CASE_KEY = "case"
DISTRIBUTIONS = {
    "uniform": ("low", "high"),
    "normal": ("mean", "std"),
    "log-uniform": ("low", "high"),
}
DEFAULT_METRIC = "claims.pose_relative_error.measured"


class SweepError(WdprError, ValueError):
    """A sweep file is wrong; every problem names the file, the key and what is allowed."""

    def __init__(self, problems: list[str]) -> None:
        self.problems = list(problems)
        super().__init__("\n".join(self.problems))


@dataclass(frozen=True)
class RunSpec:
    run_id: str
    overrides: dict[str, Any]  # swept key -> value (the grid's and the samples' values of this run)


@dataclass(frozen=True)
class Sweep:
    name: str
    path: Path
    text: str
    scenario: str  # name or resolved path
    variant: str | None
    metric: str
    fixed: dict[str, Any]
    swept_keys: list[str]
    runs: list[RunSpec] = field(repr=False)
    # name -> (keys, base values)
    scales: dict[str, tuple[list[str], list[float]]] = field(default_factory=dict)


def _is_number(value: Any) -> bool:
    return (
        isinstance(value, (int, float))
        and not isinstance(value, bool)
        and math.isfinite(float(value))
    )


def _draw(
    rng: np.random.Generator, where: str, key: str, spec: Any, n: int, problems: list[str]
) -> np.ndarray | None:
    if not isinstance(spec, dict):
        problems.append(f"{where}: samples.parameters.{key} must be a table with a distribution")
        return None
    kind = spec.get("distribution")
    if kind not in DISTRIBUTIONS:
        problems.append(
            f"{where}: samples.parameters.{key}.distribution = {kind!r} is not one of {sorted(DISTRIBUTIONS)}"
        )
        return None
    names = DISTRIBUTIONS[kind]
    for extra in sorted(set(spec) - {"distribution", *names}):
        problems.append(
            f"{where}: samples.parameters.{key}: unknown key {extra!r} for {kind} (allowed: {list(names)})"
        )
    values: list[Any] = [spec.get(n_) for n_ in names]
    bad = [(n_, v) for n_, v in zip(names, values, strict=True) if not _is_number(v)]
    if bad:
        problems += [
            f"{where}: samples.parameters.{key}.{n_} = {v!r} must be a finite number"
            for n_, v in bad
        ]
        return None
    a, b = (float(v) for v in values)
    if kind == "normal":
        if not b > 0:
            problems.append(f"{where}: samples.parameters.{key}.std = {b!r} must be > 0")
            return None
        return rng.normal(a, b, n)
    if not a < b:
        problems.append(
            f"{where}: samples.parameters.{key}: low = {a!r} must be below high = {b!r}"
        )
        return None
    if kind == "log-uniform":
        if not a > 0:
            problems.append(
                f"{where}: samples.parameters.{key}.low = {a!r} must be > 0 for log-uniform"
            )
            return None
        return np.exp(rng.uniform(math.log(a), math.log(b), n))
    return rng.uniform(a, b, n)


def load_sweep(path: str | Path) -> Sweep:
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SweepError([f"sweep file {path} does not exist"]) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SweepError([f"sweep file {path} cannot be read ({exc})"]) from exc
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SweepError([f"{path}: not valid TOML: {exc}"]) from exc
    where, problems = str(path), []
    for key in sorted(set(raw) - TOP_KEYS):
        problems.append(f"{where}: unknown key {key!r} (allowed: {sorted(TOP_KEYS)})")
    scenario = raw.get("scenario")
    if scenario is None:
        problems.append(
            f"{where}: no scenario key: scenario = NAME (a packaged scenario) or FILE.toml"
        )
        scenario = ""
    elif not isinstance(scenario, str) or not scenario:
        problems.append(
            f"{where}: scenario = {scenario!r} must name a packaged scenario or a .toml file"
        )
        scenario = ""
    elif scenario.endswith(".toml") and not Path(scenario).is_absolute():
        scenario = str((path.parent / scenario).resolve())
    variant = raw.get("variant")
    if variant is not None and not isinstance(variant, str):
        problems.append(f"{where}: variant = {variant!r} must be a variant name")
    metric = raw.get("metric", DEFAULT_METRIC)
    if not isinstance(metric, str):
        problems.append(f"{where}: metric = {metric!r} must name a column of the results")
    fixed = raw.get("set", {})
    if not isinstance(fixed, dict):
        problems.append(f"{where}: set must be a table of key = value")
        fixed = {}
    scales: dict[str, tuple[list[str], list[float]]] = {}
    for name, spec in (raw.get("scales") or {}).items():
        keys, base = (
            (spec.get("keys"), spec.get("base")) if isinstance(spec, dict) else (None, None)
        )
        if not isinstance(keys, list) or not keys or not all(isinstance(k, str) for k in keys):
            problems.append(
                f"{where}: scales.{name}.keys = {keys!r} must be a non-empty list of keys"
            )
        elif (
            not isinstance(base, list)
            or len(base) != len(keys)
            or not all(_is_number(b) for b in base)
        ):
            problems.append(
                f"{where}: scales.{name}.base = {base!r} must be {len(keys)} finite numbers, one a key"
            )
        else:
            extra = sorted(set(spec) - {"keys", "base"})
            problems += [
                f"{where}: scales.{name}: unknown key {k!r} (allowed: ['base', 'keys'])"
                for k in extra
            ]
            scales[name] = (keys, [float(b) for b in base])
    grid = raw.get("grid", {})
    if not isinstance(grid, dict):
        problems.append(f"{where}: grid must be a table of key = [values]")
        grid = {}
    for key, values in grid.items():
        if not isinstance(values, list) or not values:
            problems.append(f"{where}: grid.{key} = {values!r} must be a non-empty list of values")
        elif len({type(v) for v in values} - {int, float}) > 1 or (
            {type(v) for v in values} & {int, float} and {type(v) for v in values} - {int, float}
        ):
            problems.append(
                f"{where}: grid.{key} = {values!r} mixes types; one column has one type"
            )
    cases = raw.get("cases", {})
    if not isinstance(cases, dict) or not all(isinstance(v, dict) for v in cases.values()):
        problems.append(f"{where}: cases must be a table of name = {{ key = value, ... }}")
        cases = {}
    for name, values in cases.items():
        for key in values:
            if key in grid:
                problems.append(
                    f"{where}: cases.{name!r} sets {key!r}, which the grid sweeps; sweep each key one way"
                )
    samples = raw.get("samples", {})
    draws: dict[str, np.ndarray] = {}
    n_samples = 0
    if samples:
        if not isinstance(samples, dict):
            problems.append(f"{where}: samples must be a table (n, seed, parameters)")
        else:
            for key in sorted(set(samples) - {"n", "seed", "parameters"}):
                problems.append(
                    f"{where}: samples: unknown key {key!r} (allowed: ['n', 'parameters', 'seed'])"
                )
            given, seed = samples.get("n"), samples.get("seed", 0)
            if isinstance(given, int) and not isinstance(given, bool) and given >= 1:
                n_samples = given
            else:
                problems.append(f"{where}: samples.n = {given!r} must be an integer >= 1")
            if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
                problems.append(f"{where}: samples.seed = {seed!r} must be an integer >= 0")
                seed = 0
            parameters = samples.get("parameters", {})
            if not isinstance(parameters, dict) or not parameters:
                problems.append(f"{where}: samples.parameters must be a table of at least one key")
                parameters = {}
            rng = np.random.default_rng(seed)
            for key in sorted(parameters):  # sorted: the draws do not depend on the file's order
                if key in grid:
                    problems.append(
                        f"{where}: samples.parameters.{key} is also in grid; sweep each key one way"
                    )
                drawn = (
                    _draw(rng, where, key, parameters[key], n_samples, problems)
                    if n_samples
                    else None
                )
                if drawn is not None:
                    draws[key] = drawn
    if not grid and not draws and not cases and not problems:
        problems.append(f"{where}: nothing to sweep: give a [grid], [cases] or [samples]")
    if problems:
        raise SweepError(problems)
    runs: list[RunSpec] = []
    grid_points = list(itertools.product(*grid.values())) if grid else [()]
    case_items = list(cases.items()) or [(None, {})]
    for gi, point in enumerate(grid_points):
        base = dict(zip(grid, point, strict=True))
        for ci, (case, values) in enumerate(case_items):
            for si in range(n_samples if draws else 1):
                overrides = {
                    **base,
                    **({CASE_KEY: case} if case is not None else {}),
                    **values,
                    **{k: float(v[si]) for k, v in draws.items()},
                }
                run_id = (
                    (f"g{gi:04d}" if grid else "")
                    + (f"c{ci:03d}" if cases else "")
                    + (f"s{si:05d}" if draws else "")
                )
                runs.append(RunSpec(run_id, overrides))
    swept = list(grid) + ([CASE_KEY] if cases else []) + sorted(draws)
    for key, values in grid.items():
        if key in scales and not all(_is_number(v) for v in values):
            problems.append(f"{where}: grid.{key} = {values!r}: a scale takes finite numbers")
    if problems:
        raise SweepError(problems)
    return Sweep(
        str(raw.get("name", path.stem)),
        path,
        text,
        scenario,
        variant,
        metric,
        dict(fixed),
        swept,
        runs,
        scales,
    )
