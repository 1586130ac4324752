"""A sweep's runs as scenarios: the base scenario's table with a run's values put in, checked
the way `wdpr-cosim run` checks a scenario, and more: the components are built (not started),
so an FMU parameter of the wrong type or outside its declared range, or an option that a block
refuses, is found for every run before the first one starts."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import tomli_w

from component_api.errors import ScenarioError
from orchestrator.cosim.run import make_components
from orchestrator.cosim.scenario import (
    Scenario,
    check_wiring,
    read_scenario_table,
    scenario_from_table,
)
from orchestrator.sweep.spec import CASE_KEY, RunSpec, Sweep, SweepError

VARIANT_KEY = "variant"


def put(table: dict, key: str, value: Any, variant: str | None) -> str:
    """Put ``value`` at the dotted ``key`` of a scenario table; '' or the problem. A component key
    that the run's variant also sets is put there too, so the swept value wins."""
    parts = key.split(".")
    if parts[0] != "components":
        if len(parts) != 1:
            return f"{key!r}: a top-level key has no dots (components.<name>.<option> or .parameters.<name>)"
        table[key] = value
        return ""
    components = table.get("components", {})
    if len(parts) < 3 or parts[1] not in components:
        return (
            f"{key!r}: no component {parts[1]!r} (components: {sorted(components)})"
            if len(parts) >= 2
            else f"{key!r}: name a component and an option"
        )
    comp = components[parts[1]]
    if parts[2] == "parameters":
        if len(parts) != 4:
            return f"{key!r}: an FMU parameter key reads components.<name>.parameters.<parameter>"
        if comp.get("type") != "fmu":
            return f"{key!r}: component {parts[1]!r} is a {comp.get('type')} block, which has options, not parameters"
        comp.setdefault("parameters", {})[parts[3]] = value
        target = parts[3]
    else:
        if len(parts) != 3:
            return f"{key!r}: a component option key reads components.<name>.<option>"
        comp[parts[2]] = value
        target = parts[2]
    overrides = table.get("variants", {}).get(variant, {}).get(parts[1], {}) if variant else {}
    if target in overrides:
        overrides[target] = value
    return ""


def run_scenario_of(
    sweep: Sweep, run: RunSpec, base: tuple[Path, str, dict]
) -> tuple[Scenario, str | None]:
    """The scenario (and variant) of one run; ScenarioError or SweepError naming the run's key."""
    path, _, raw = base
    table = copy.deepcopy(raw)
    values = {**sweep.fixed, **run.overrides}
    values.pop(CASE_KEY, None)  # a name, not a scenario key
    variant = values.pop(VARIANT_KEY, sweep.variant) or None
    # a scale stands for its keys, each at base x scale
    for name, (keys, unit_values) in sweep.scales.items():
        if name in values:
            factor = float(values.pop(name))
            values.update({key: b * factor for key, b in zip(keys, unit_values, strict=True)})
    problems = [
        f"{sweep.path}: run {run.run_id}: {p}"
        for key, value in values.items()
        if (p := put(table, key, value, variant))
    ]
    if variant is not None and variant not in table.get("variants", {}):
        problems.append(
            f"{sweep.path}: run {run.run_id}: variant = {variant!r} is not a variant of {path.name} "
            f"({sorted(table.get('variants', {}))})"
        )
    if problems:
        raise SweepError(problems)
    header = f"# sweep {sweep.name}, run {run.run_id}: {path.name} with " + ", ".join(
        f"{k} = {v!r}" for k, v in values.items()
    )
    text = header + (f", variant {variant}" if variant else "") + "\n" + tomli_w.dumps(table)
    return scenario_from_table(table, path, text), variant


def check_runs(
    sweep: Sweep, max_runs: int | None = None
) -> list[tuple[RunSpec, Scenario, str | None]]:
    """Every run's scenario, checked with its components built (not started). Raises SweepError
    listing the problems (the first of each kind of key, with how many runs share it)."""
    base = read_scenario_table(sweep.scenario)
    runs = sweep.runs[:max_runs] if max_runs else sweep.runs
    checked: list = []
    problems: dict[str, list[str]] = {}
    for run in runs:
        try:
            scenario, variant = run_scenario_of(sweep, run, base)
            components = make_components(scenario, variant, None)
            check_wiring(scenario, {n: (c.inputs, c.outputs) for n, c in components.items()})
            checked.append((run, scenario, variant))
        except (ScenarioError, SweepError) as exc:
            for problem in exc.problems:
                key = problem.split(": ", 2)[-1].split(" = ")[0]
                problems.setdefault(key, []).append(problem)
    if problems:
        lines = [
            found[0] + (f" (and {len(found) - 1} more runs)" if len(found) > 1 else "")
            for found in problems.values()
        ]
        raise SweepError(lines)
    return checked
