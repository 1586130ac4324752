"""A scenario as an SSP 1.0 package (System Structure and Parameterization): ``wdpr-cosim
export-ssp SCENARIO [--variant V] [--out FILE.ssp]``.

The package holds ``SystemStructure.ssd`` (one system: its components, each an FMU under
``resources/`` with its connectors, typed and with units, and the scalar connections), one
``.ssv`` parameter set a component (the values the scenario gives, after its variant's
overrides), and the FMUs themselves. The signal blocks become the trajectory and disturbance
FMUs (``trajectory_fmu``, ``disturbance_fmu``), so the exported system is FMUs only; a hardware
adapter has no FMU and is refused. The stop time is the ``DefaultExperiment``'s; the step size,
the master's order and its algorithm, which SSP 1.0 has no element for, are a vendor annotation
(``org.wdpr-cosim.master``) that ``wdpr-cosim run FILE.ssp`` reads and another tool may
ignore. The XML is written with lxml (the library FMPy's SSP reader and
schema validation use).
"""

from __future__ import annotations

import zipfile
from pathlib import Path
from typing import Any, cast

from lxml import etree

from component_api.component import Component
from component_api.errors import ScenarioError
from orchestrator.cosim.blocks import DisturbanceBlock, TrajectoryBlock
from orchestrator.cosim.scenario import Scenario, check_wiring

SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
FMU_TYPE = "application/x-fmu-sharedlibrary"
MASTER_ANNOTATION = "org.wdpr-cosim.master"
# the FMU a signal block becomes
BLOCK_FMUS = {"trajectory": "WDPRTrajectory", "disturbance": "WDPRDisturbance"}


def _q(namespace: str, tag: str) -> str:
    return f"{{{namespace}}}{tag}"


def block_parameters(block: Component, options: dict[str, Any]) -> dict[str, Any]:
    """The FMU parameters that make the FMU of a signal block compute what the block does (the
    block's own resolution of its ``options``: the same numbers, bit for bit)."""
    if isinstance(block, TrajectoryBlock):
        amplitudes = dict(options.get("amplitudes", {}))
        return {"trajectory": block.trajectory.name, **{k: float(v) for k, v in amplitudes.items()}}
    block_d = cast("DisturbanceBlock", block)
    out: dict[str, Any] = {f"d{k + 1}": c for k, c in enumerate(block_d.coefficients)}
    out.update(
        include_weight=block_d.include_weight,
        mass_kg=block_d.mass_kg,
        gravity_m_per_s2=block_d.gravity,
    )
    out.update({f"axis_scales[{k + 1}]": float(s) for k, s in enumerate(block_d.scales)})
    return out


# the SI base exponents of the symbols our FMUs' units are written in (rad is its own base
# unit in SSP, as in FMI)
_SYMBOLS = {
    "m": {"m": 1},
    "s": {"s": 1},
    "kg": {"kg": 1},
    "rad": {"rad": 1},
    "N": {"kg": 1, "m": 1, "s": -2},
    "1": {},
}


def si_exponents(unit: str) -> dict[str, int]:
    """SSP BaseUnit exponents of a unit such as ``N.m.s/rad`` or ``m/s2`` ({} for one it cannot
    read: the unit is then declared without a base, and its name still says what it is)."""
    out: dict[str, int] = {}
    numerator, _, denominator = unit.partition("/")
    for sign, part in ((1, numerator), (-1, denominator)):
        for factor in filter(None, part.split(".")):
            symbol = factor.rstrip("0123456789")
            power = int(factor[len(symbol) :] or 1)
            if symbol not in _SYMBOLS:
                return {}
            for base, exponent in _SYMBOLS[symbol].items():
                out[base] = out.get(base, 0) + sign * power * exponent
    return out


def _text(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)  # the shortest text that reads back as the same double
    return str(value)


def export_ssp(scenario: Scenario, variant: str | None, out: Path) -> Path:
    """Write ``scenario`` (with ``variant``'s overrides) as an SSP package at ``out``."""
    from fmpy import read_model_description

    from orchestrator.cosim.run import component_settings, fmu_path, make_components

    if scenario.variants and variant is None:
        raise ScenarioError(
            [
                f"{scenario.path}: has variants {sorted(scenario.variants)}: export one with --variant"
            ]
        )
    settings = component_settings(scenario, variant)
    problems = [
        f"components.{name}: a {spec.type} component has no FMU: SSP holds FMUs only"
        for name, spec in scenario.components.items()
        if spec.type != "fmu" and spec.type not in BLOCK_FMUS
    ]
    if problems:
        raise ScenarioError(problems)
    components = make_components(scenario, variant, None)
    links = check_wiring(scenario, {n: (c.inputs, c.outputs) for n, c in components.items()})
    sources: dict[str, tuple[Path, dict[str, Any]]] = {  # component -> (FMU, parameters)
        name: (fmu_path(spec.options["fmu"]), dict(settings[name]))
        if spec.type == "fmu"
        else (fmu_path(BLOCK_FMUS[spec.type]), block_parameters(components[name], settings[name]))
        for name, spec in scenario.components.items()
    }
    descriptions = {name: read_model_description(str(path)) for name, (path, _) in sources.items()}

    root = etree.Element(
        _q(SSD, "SystemStructureDescription"),
        nsmap={"ssc": SSC, "ssd": SSD, "ssv": SSV},
        version="1.0",
        name=scenario.name,
        generationTool="wdpr-cosim",
    )
    system = etree.SubElement(root, _q(SSD, "System"), name=scenario.name)
    if scenario.description:
        system.set("description", scenario.description)
    elements = etree.SubElement(system, _q(SSD, "Elements"))
    units: set[str] = set()
    files: dict[str, bytes] = {}
    for name in scenario.order:
        path, parameters = sources[name]
        md = descriptions[name]
        component = etree.SubElement(
            elements,
            _q(SSD, "Component"),
            name=name,
            type=FMU_TYPE,
            source=f"resources/{path.name}",
        )
        connectors = etree.SubElement(component, _q(SSD, "Connectors"))
        for v in md.modelVariables:
            if v.causality not in ("input", "output", "parameter"):
                continue
            connector = etree.SubElement(connectors, _q(SSD, "Connector"), name=v.name)
            connector.set("kind", v.causality)
            kind = etree.SubElement(connector, _q(SSC, v.type))
            if v.type == "Real" and v.unit:
                kind.set("unit", v.unit)
                units.add(v.unit)
        bindings = etree.SubElement(component, _q(SSD, "ParameterBindings"))
        etree.SubElement(bindings, _q(SSD, "ParameterBinding"), source=f"resources/{name}.ssv")
        files[f"resources/{name}.ssv"] = _parameter_set(name, parameters, md)
        files[f"resources/{path.name}"] = path.read_bytes()
    connections = etree.SubElement(system, _q(SSD, "Connections"))
    for source, source_port, target, target_port in links:
        etree.SubElement(
            connections,
            _q(SSD, "Connection"),
            startElement=source,
            startConnector=source_port,
            endElement=target,
            endConnector=target_port,
        )
    if units:
        table = etree.SubElement(root, _q(SSD, "Units"))
        for unit in sorted(units):
            exponents = {k: str(v) for k, v in si_exponents(unit).items() if v}
            etree.SubElement(
                etree.SubElement(table, _q(SSC, "Unit"), name=unit), _q(SSC, "BaseUnit"), exponents
            )
    etree.SubElement(
        root,
        _q(SSD, "DefaultExperiment"),
        startTime="0.0",
        stopTime=repr(float(scenario.stop_time_s)),
    )
    annotation = etree.SubElement(
        etree.SubElement(root, _q(SSD, "Annotations")),
        _q(SSC, "Annotation"),
        type=MASTER_ANNOTATION,
    )
    etree.SubElement(
        annotation,
        "master",
        algorithm=scenario.algorithm,
        stepSize=repr(float(scenario.step_s)),
        order=" ".join(scenario.order),
        variant=variant or "",
    )
    out.parent.mkdir(parents=True, exist_ok=True)
    partial = out.with_suffix(out.suffix + ".part")
    with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as archive:
        archive.writestr(
            "SystemStructure.ssd",
            etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True),
        )
        for member, data in files.items():
            archive.writestr(member, data)
    partial.replace(out)
    return out


def _parameter_set(name: str, parameters: dict[str, Any], md: Any) -> bytes:
    """An SSV file of a component's parameter values, each of its FMU variable's type."""
    types = {v.name: v.type for v in md.modelVariables}
    problems = [
        f"components.{name}.{p}: the FMU has no parameter {p!r}"
        for p in parameters
        if p not in types
    ]
    if problems:
        raise ScenarioError(problems)
    root = etree.Element(
        _q(SSV, "ParameterSet"), nsmap={"ssv": SSV, "ssc": SSC}, version="1.0", name=name
    )
    values = etree.SubElement(root, _q(SSV, "Parameters"))
    for parameter, value in parameters.items():
        entry = etree.SubElement(values, _q(SSV, "Parameter"), name=parameter)
        etree.SubElement(entry, _q(SSV, types[parameter]), value=_text(value))
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)
