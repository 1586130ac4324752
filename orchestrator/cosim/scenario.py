"""Scenarios as data: components, parameters, connections and the master algorithm, from TOML.

    name = "paper-6dof"
    stop_time_s = 10.0
    step_s = 5e-4
    algorithm = "gauss-seidel"            # or "jacobi"
    order = ["trajectory", "controller", "plant"]
    connections = ["trajectory.Xd -> controller.Xd", "plant.X -> controller.X", ...]
    unconnected = ["plant.w_ext"]         # inputs left at their start values, on purpose

    [components.plant]
    type = "fmu"                          # or "trajectory", "disturbance"
    fmu = "WDPRPlant"                     # a name in dist/ or a path to an .fmu
    parameters = { wire_model = "rigid" }

A port without an index ("plant.X") stands for all of X[1..n]. Checked at load: unknown keys,
names that do not exist (with close matches suggested), and every input driven exactly once
(or listed in ``unconnected``). Checks that need the components' ports run in
:func:`check_wiring` once the components are built.
"""

from __future__ import annotations

import difflib
import math
import tomllib
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from component_api.errors import ScenarioError
from orchestrator.cosim.component_types import COMPONENT_TYPES, allowed_keys
from orchestrator.log.mcap_writer import (
    COMPRESSIONS,
    DEFAULT_ENCODING,
    LOG_ENCODINGS,
    chunk_compression,
)

SCENARIO_DIR = Path(__file__).resolve().parents[2] / "scenarios"
ALGORITHMS = ("gauss-seidel", "jacobi")
TOP_KEYS = {
    "name",
    "description",
    "stop_time_s",
    "step_s",
    "algorithm",
    "order",
    "connections",
    "unconnected",
    "components",
    "variants",
    "log_every",
    "log_compression",
    "log_encoding",
}


@dataclass(frozen=True)
class ComponentSpec:
    name: str
    type: str
    options: dict[str, Any]  # everything but type and parameters
    parameters: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Connection:
    source: str  # "component.port" (possibly a vector shorthand)
    target: str


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str
    path: Path
    text: str  # the file as read, for the log's attachment
    stop_time_s: float
    step_s: float
    algorithm: str
    order: list[str]
    components: dict[str, ComponentSpec]
    connections: list[Connection]
    unconnected: list[str]
    variants: dict[str, dict[str, dict[str, Any]]]  # variant -> component -> parameter overrides
    log_every: int = 1
    # of the MCAP chunks (orchestrator.log.mcap_writer.COMPRESSIONS)
    log_compression: str | None = None  # None: the encoding's (DEFAULT_COMPRESSIONS)
    log_encoding: str = DEFAULT_ENCODING

    @property
    def chunk_compression(self) -> str:
        """The log's chunk compression: the scenario's, else its encoding's default."""
        return chunk_compression(self.log_compression, self.log_encoding)


def _suggest(word: str, options: Iterable[str]) -> str:
    close = difflib.get_close_matches(word, list(options), n=3)
    return (
        f" (did you mean {', '.join(repr(c) for c in close)}?)"
        if close
        else f" (known: {sorted(options)})"
    )


def find_scenario(name_or_path: str | Path) -> Path:
    path = Path(name_or_path)
    if path.suffix == ".toml" and path.exists():
        return path
    candidate = SCENARIO_DIR / f"{name_or_path}.toml"
    if candidate.exists():
        return candidate
    known = sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))
    raise ScenarioError(
        [
            (
                f"scenario {str(name_or_path)!r} is neither a file nor a packaged "
                f"scenario{_suggest(str(name_or_path), known)}"
            )
        ]
    )


def read_scenario_table(name_or_path: str | Path) -> tuple[Path, str, dict]:
    """(path, text, parsed table) of a scenario file, before any check of its contents."""
    path = find_scenario(name_or_path)
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError([f"{path}: not UTF-8 text (byte {exc.start}: {exc.reason})"]) from exc
    except OSError as exc:
        raise ScenarioError([f"{path}: cannot be read ({exc.strerror})"]) from exc
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError([f"{path}: not valid TOML: {exc}"]) from exc
    return path, text, raw


def load_scenario(name_or_path: str | Path) -> Scenario:
    path, text, raw = read_scenario_table(name_or_path)
    return scenario_from_table(raw, path, text)


def scenario_from_table(raw: dict, path: Path, text: str) -> Scenario:
    """A Scenario from a parsed scenario table (``text``: what the log attaches as the scenario),
    with every check of :func:`load_scenario`."""
    where = str(path)
    problems: list[str] = []
    for key in sorted(set(raw) - TOP_KEYS):
        problems.append(f"{where}: unknown key {key!r}{_suggest(key, TOP_KEYS)}")
    components: dict[str, ComponentSpec] = {}
    for name, table in (raw.get("components") or {}).items():
        if not isinstance(table, dict):
            problems.append(f"{where}: components.{name} must be a table")
            continue
        kind = table.get("type")
        if kind not in COMPONENT_TYPES:
            problems.append(
                f"{where}: components.{name}.type = {kind!r} is not one of {COMPONENT_TYPES}"
            )
        else:
            allowed = allowed_keys(kind)
            for key in sorted(set(table) - allowed):
                problems.append(
                    f"{where}: components.{name}: unknown key {key!r} for a {kind} component"
                    f"{_suggest(key, allowed)}"
                )
        if kind == "fmu" and not isinstance(table.get("fmu"), str):
            problems.append(
                f"{where}: components.{name}.fmu must name an FMU (e.g. 'WDPRPlant') or a path"
            )
        options = {k: v for k, v in table.items() if k not in ("type", "parameters")}
        components[name] = ComponentSpec(
            name, str(kind), options, dict(table.get("parameters") or {})
        )
    if not components:
        problems.append(f"{where}: no [components]")
    times: dict[str, float] = {}  # stop_time_s and step_s, those that are valid
    for key in ("stop_time_s", "step_s"):
        value = raw.get(key)
        if isinstance(value, (int, float)) and not isinstance(value, bool) and 0 < value < math.inf:
            times[key] = float(value)
        else:
            problems.append(f"{where}: {key} = {value!r} must be a finite number > 0")
    stop, step = times.get("stop_time_s", math.nan), times.get("step_s", math.nan)
    if step > stop:
        problems.append(f"{where}: step_s = {step:g} is longer than stop_time_s = {stop:g}")
    algorithm = raw.get("algorithm", "gauss-seidel")
    if algorithm not in ALGORITHMS:
        problems.append(
            f"{where}: algorithm = {algorithm!r} is not one of {ALGORITHMS}{_suggest(str(algorithm), ALGORITHMS)}"
        )
    order = list(raw.get("order", components))
    for name in sorted({n for n in order if order.count(n) > 1}, key=str):
        problems.append(
            f"{where}: order names {name!r} {order.count(name)} times; each component steps once a step"
        )
    for name in order:
        if name not in components:
            problems.append(
                f"{where}: order names {name!r}, which is not a component{_suggest(name, components)}"
            )
    for name in components:
        if name not in order:
            problems.append(f"{where}: component {name!r} is missing from order")
    connections = []
    for i, text_conn in enumerate(raw.get("connections", [])):
        parts = [p.strip() for p in str(text_conn).split("->")]
        if len(parts) != 2 or not all("." in p for p in parts):
            problems.append(
                f"{where}: connections[{i}] = {text_conn!r} must read 'source.port -> target.port'"
            )
            continue
        for end in parts:
            comp = end.split(".", 1)[0]
            if comp not in components:
                problems.append(
                    f"{where}: connections[{i}]: no component {comp!r}{_suggest(comp, components)}"
                )
        connections.append(Connection(parts[0], parts[1]))
    variants = raw.get("variants", {})
    for variant, overrides in variants.items():
        for comp, values in overrides.items():
            if comp not in components:
                problems.append(
                    f"{where}: variants.{variant}: no component {comp!r}{_suggest(comp, components)}"
                )
            # an FMU's overrides are its parameters, checked when it loads
            elif components[comp].type in COMPONENT_TYPES and components[comp].type != "fmu":
                allowed = allowed_keys(components[comp].type) - {"type"}
                for key in sorted(set(values) - allowed):
                    problems.append(
                        f"{where}: variants.{variant}.{comp}: unknown key {key!r} for a "
                        f"{components[comp].type} component{_suggest(key, allowed)}"
                    )
    log_every = raw.get("log_every", 1)
    if not isinstance(log_every, int) or log_every < 1:
        problems.append(f"{where}: log_every = {log_every!r} must be an integer >= 1")
    log_encoding = raw.get("log_encoding", DEFAULT_ENCODING)
    if not isinstance(log_encoding, str) or log_encoding not in LOG_ENCODINGS:
        problems.append(
            f"{where}: log_encoding = {log_encoding!r} must be one of {list(LOG_ENCODINGS)}"
        )
    log_compression = raw.get("log_compression")  # None: the encoding's
    if log_compression is not None and (
        not isinstance(log_compression, str) or log_compression not in COMPRESSIONS
    ):
        problems.append(
            f"{where}: log_compression = {log_compression!r} must be one of {list(COMPRESSIONS)}"
        )
    if problems:
        raise ScenarioError(problems)
    return Scenario(
        str(raw.get("name", path.stem)),
        str(raw.get("description", "")),
        path,
        text,
        stop,
        step,
        algorithm,
        order,
        components,
        connections,
        list(raw.get("unconnected", [])),
        variants,
        log_every,
        log_compression,
        log_encoding,
    )


def check_wiring(
    scenario: Scenario, ports: dict[str, tuple[list[str], list[str]]]
) -> list[tuple[str, str, str, str]]:
    """Resolve connections against the components' (inputs, outputs); return scalar links
    (source component, source port, target component, target port). Raises ScenarioError."""
    where = str(scenario.path)
    problems: list[str] = []
    links: list[tuple[str, str, str, str]] = []

    def expand(end: str, index: int, kind: int) -> list[str] | None:
        comp, port = end.split(".", 1)
        names = ports[comp][kind]
        if port in names:
            return [port]
        vector = [n for n in names if n.startswith(port + "[")]
        if vector:
            return vector
        label = "output" if kind == 1 else "input"
        problems.append(
            f"{where}: connections[{index}]: {comp} has no {label} {port!r}{_suggest(port, names)}"
        )
        return None

    broken: set[str] = set()  # components a refused connection was to feed
    for i, conn in enumerate(scenario.connections):
        src, dst = expand(conn.source, i, 1), expand(conn.target, i, 0)
        if src is None or dst is None:
            broken.add(conn.target.split(".", 1)[0])
            continue
        if len(src) != len(dst):
            problems.append(
                f"{where}: connections[{i}]: {conn.source} has {len(src)} values, {conn.target} {len(dst)}"
            )
            continue
        sc, dc = conn.source.split(".", 1)[0], conn.target.split(".", 1)[0]
        links += [(sc, s, dc, d) for s, d in zip(src, dst, strict=True)]
    driven: dict[tuple[str, str], int] = {}
    for _, _, dc, dp in links:
        driven[(dc, dp)] = driven.get((dc, dp), 0) + 1
    allowed_open = set()
    for entry in scenario.unconnected:
        comp, _, port = entry.partition(".")
        if comp not in ports:
            problems.append(
                f"{where}: unconnected names {comp!r}, which is not a component{_suggest(comp, ports)}"
            )
            continue
        matched = [p for p in ports[comp][0] if p == port or p.startswith(port + "[")]
        if not matched:
            problems.append(
                f"{where}: unconnected: {comp} has no input {port!r}{_suggest(port, ports[comp][0])}"
            )
        allowed_open |= {(comp, p) for p in matched}
    for comp, (inputs, _) in ports.items():
        undriven: dict[str, list[str]] = {}  # vector (or scalar) name -> its inputs not driven
        for port in inputs:
            count = driven.get((comp, port), 0)
            if count > 1:
                problems.append(f"{where}: input {comp}.{port} is driven {count} times")
            elif count == 0 and (comp, port) not in allowed_open:
                undriven.setdefault(port.split("[", 1)[0], []).append(port)
        if comp in broken:  # a connection to it was refused above: that is the problem to fix
            continue
        for name, open_ports in undriven.items():
            if len(open_ports) == 1:
                what = f"input {comp}.{open_ports[0]} is not driven (connect it or list it"
            else:
                indices = ", ".join(p[len(name) :] for p in open_ports)
                what = f"inputs {comp}.{name} {indices} are not driven (connect them or list them"
            problems.append(f"{where}: {what} in unconnected)")
    if problems:
        raise ScenarioError(problems)
    return links
