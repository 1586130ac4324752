"""An SSP 1.0 package as a scenario: ``wdpr-cosim run FILE.ssp``.

What runs: one system of FMI 2.0 co-simulation FMUs inside the package, their parameter values
(``.ssv`` files or inline ``ParameterValues``), and scalar connections between their
connectors; the stop time is the ``DefaultExperiment``'s. SSP 1.0 has no element for the step
size or the order the master steps the components in: the ``org.wdpr-cosim.master``
annotation gives both when there is one (``export-ssp`` writes it), else the step is the
smallest of the FMUs' default experiments and the order that of ``Elements``; an
input no connection drives keeps its start value, as SSP says. The package becomes the table a
scenario file would give (``scenario_from_table``), so every check of a scenario applies.

Checked before anything runs, each a one-line error naming the file, the element and, where the
schema gives one, the line: the archive, the SSD against the SSP 1.0 schemas FMPy ships
(lxml), each SSV likewise, every connection's two ends (the component, its connector in the
SSD and in the FMU's model description, and that both ends have one type). SSP features this
master does not implement are refused by name, not ignored: nested systems, connectors of the
system, signal dictionaries, parameter mappings, parameter binding prefixes, connection
transformations, components that are not FMUs or not co-simulation, FMUs outside the package.
"""

from __future__ import annotations

import hashlib
import io
import os
import zipfile
from pathlib import Path
from typing import Any

from lxml import etree

from component_api.errors import ScenarioError
from orchestrator.cosim.scenario import Scenario, scenario_from_table
from orchestrator.ssp.export import FMU_TYPE, MASTER_ANNOTATION, SSC, SSD, SSV

NS = {"ssc": SSC, "ssd": SSD, "ssv": SSV}
SSD_FILE = "SystemStructure.ssd"


def _schema(name: str) -> etree.XMLSchema:
    import fmpy.ssp

    return etree.XMLSchema(file=str(Path(fmpy.ssp.__file__).parent / "schema" / name))


def _parse(where: str, data: bytes, schema: str) -> etree._Element:
    """The XML root of ``data``, valid against ``schema``, or a ScenarioError at its first line."""
    try:
        root = etree.parse(io.BytesIO(data)).getroot()
    except etree.XMLSyntaxError as exc:
        raise ScenarioError([f"{where} line {exc.lineno}: not XML ({exc.msg})"]) from exc
    validator = _schema(schema)
    if not validator.validate(root):
        errors = list(validator.error_log)
        first = errors[0]
        more = f" (and {len(errors) - 1} more)" if len(errors) > 1 else ""
        raise ScenarioError(
            [f"{where} line {first.line}: fails the SSP schema: {first.message}{more}"]
        )
    return root


def _refuse_unsupported(where: str, system: etree._Element) -> None:
    unsupported = {
        "ssd:Connectors": "connectors of the system itself",
        "ssd:Elements/ssd:System": "a nested system",
        "ssd:Elements/ssd:SignalDictionaryReference": "a signal dictionary reference",
        "ssd:SignalDictionaries": "signal dictionaries",
        "ssd:ParameterBindings": "parameter bindings of the system",
        ".//ssd:ParameterMapping": "a parameter mapping",
        "ssd:Connections/ssd:Connection/ssc:LinearTransformation": "a connection transformation",
        "ssd:Connections/ssd:Connection/ssc:BooleanMappingTransformation": "a connection transformation",
        "ssd:Connections/ssd:Connection/ssc:IntegerMappingTransformation": "a connection transformation",
        "ssd:Connections/ssd:Connection/ssc:EnumerationMappingTransformation": "a connection transformation",
    }
    for path, what in unsupported.items():
        found = system.find(path, NS)
        if found is not None:
            raise ScenarioError(
                [
                    (
                        f"{where} line {found.sourceline}: {what} "
                        f"(<{etree.QName(found).localname}>) is not supported by this master"
                    )
                ]
            )


def _value(where: str, element: etree._Element) -> Any:
    """A parameter's value from its ssv:Real / Integer / Boolean / String child."""
    for child in element:
        kind, text = etree.QName(child).localname, child.get("value")
        if kind == "Real":
            return float(text)
        if kind == "Integer":
            return int(text)
        if kind == "Boolean":
            return text in ("true", "1")
        if kind == "String":
            return text
        raise ScenarioError(
            [f"{where} line {child.sourceline}: a {kind} parameter value is not supported"]
        )
    raise ScenarioError([f"{where} line {element.sourceline}: parameter without a value"])


def _parameters(where: str, archive: zipfile.ZipFile, component: etree._Element) -> dict:
    out: dict[str, Any] = {}
    for binding in component.findall("ssd:ParameterBindings/ssd:ParameterBinding", NS):
        at = f"{where} line {binding.sourceline}"
        if binding.get("prefix"):
            raise ScenarioError([f"{at}: a parameter binding prefix is not supported"])
        inline = binding.find("ssd:ParameterValues/ssv:ParameterSet", NS)
        if inline is not None:
            root, source = inline, f"{where} (inline ParameterValues)"
        else:
            member = binding.get("source")
            if member is None or member not in archive.namelist():
                raise ScenarioError([f"{at}: parameter values {member!r} are not in the package"])
            source = f"{where.split(':')[0]}:{member}"
            root = _parse(source, archive.read(member), "SystemStructureParameterValues.xsd")
        for parameter in root.findall("ssv:Parameters/ssv:Parameter", NS):
            out[parameter.get("name")] = _value(source, parameter)
    return out


def _package_folder(path: Path) -> Path:
    """Where the package's FMUs are extracted: a folder keyed by the package's content."""
    digest = hashlib.sha256(path.read_bytes()).hexdigest()[:16]
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "wdpr-cosim" / "ssp" / digest


def _extracted(folder: Path, archive: zipfile.ZipFile, member: str) -> Path:
    """An FMU of the package as a file of its own in ``folder``."""
    target = folder / Path(member).name
    if not target.exists():
        folder.mkdir(parents=True, exist_ok=True)
        partial = target.with_suffix(f".fmu.{os.getpid()}.part")
        partial.write_bytes(archive.read(member))
        partial.replace(target)
    return target


def load_ssp(path: Path) -> Scenario:
    """The scenario an SSP package describes (see the module docstring); ScenarioError else."""
    from fmpy import read_model_description

    if not path.is_file():
        raise ScenarioError([f"{path}: no such file"])
    if not zipfile.is_zipfile(path):
        raise ScenarioError([f"{path}: not an SSP package (not a zip archive)"])
    try:
        archive = zipfile.ZipFile(path)
        names = archive.namelist()
        if SSD_FILE not in names:
            raise ScenarioError([f"{path}: not an SSP package (no {SSD_FILE} in it)"])
        text = archive.read(SSD_FILE)
    except (zipfile.BadZipFile, OSError, EOFError) as exc:
        raise ScenarioError([f"{path}: a corrupt SSP package ({exc})"]) from exc
    where = f"{path}:{SSD_FILE}"
    root = _parse(where, text, "SystemStructureDescription.xsd")
    system = root.find("ssd:System", NS)
    _refuse_unsupported(where, system)
    folder = _package_folder(path)
    components: dict[str, dict] = {}
    ports: dict[str, dict[str, str | None]] = {}  # component -> connector -> its type
    inputs: dict[str, list[str]] = {}
    order: list[str] = []
    suggested_steps: list[float | None] = []
    for component in system.findall("ssd:Elements/ssd:Component", NS):
        name, at = component.get("name"), f"{where} line {component.sourceline}"
        kind = component.get("type", FMU_TYPE)
        if kind != FMU_TYPE:
            raise ScenarioError([f"{at}: component {name!r} is of type {kind!r}; only FMUs run"])
        if component.get("implementation", "any") not in ("any", "CoSimulation"):
            raise ScenarioError(
                [
                    (
                        f"{at}: component {name!r}: implementation "
                        f"{component.get('implementation')!r} is not supported (co-simulation only)"
                    )
                ]
            )
        source = component.get("source", "")
        if source not in names:
            raise ScenarioError(
                [f"{at}: component {name!r}: its FMU {source!r} is not in the package"]
            )
        try:
            fmu = _extracted(folder, archive, source)
            md = read_model_description(str(fmu))
        except Exception as exc:  # FMPy's own errors: not a zip, no modelDescription.xml, ...
            raise ScenarioError(
                [f"{at}: component {name!r}: {source} is not an FMU ({exc})"]
            ) from exc
        suggested_steps.append(
            float(md.defaultExperiment.stepSize)
            if md.defaultExperiment is not None and md.defaultExperiment.stepSize
            else None
        )
        if md.coSimulation is None:
            raise ScenarioError([f"{at}: component {name!r}: {source} is not a co-simulation FMU"])
        types = {v.name: v.type for v in md.modelVariables}
        declared = {  # each SSD connector's type, None where the SSD gives none
            connector.get("name"): next(
                (etree.QName(c).localname for c in connector if etree.QName(c).namespace == SSC),
                None,
            )
            for connector in component.findall("ssd:Connectors/ssd:Connector", NS)
        }
        for n, t in declared.items():
            if n in types and t is not None and t != types[n]:
                raise ScenarioError(
                    [f"{at}: connector {name}.{n} is {t} in the SSD and {types[n]} in {source}"]
                )
        # the FMU's variables, and the connectors the SSD declares besides (of its type)
        ports[name] = {**types, **{n: t for n, t in declared.items() if n not in types}}
        inputs[name] = [v.name for v in md.modelVariables if v.causality == "input"]
        parameters = _parameters(where, archive, component)
        components[name] = {"type": "fmu", "fmu": str(fmu), "parameters": parameters}
        order.append(name)
    connections, driven = [], set()
    for c in system.findall("ssd:Connections/ssd:Connection", NS):
        at = f"{where} line {c.sourceline}"
        ends = []
        for side in ("start", "end"):
            element, connector = c.get(f"{side}Element"), c.get(f"{side}Connector")
            if element is None:
                raise ScenarioError(
                    [
                        f"{at}: a connection to the system's own connector {connector!r} is not supported"
                    ]
                )
            if element not in ports:
                raise ScenarioError(
                    [f"{at}: {side}Element {element!r} is not a component; components: {order}"]
                )
            if connector not in ports[element]:
                raise ScenarioError([f"{at}: component {element!r} has no connector {connector!r}"])
            ends.append((element, connector, ports[element][connector]))
        (a, p, ta), (b, q, tb) = ends
        if ta != tb:
            raise ScenarioError(
                [f"{at}: {a}.{p} is {ta} and {b}.{q} is {tb}: a connection joins one type"]
            )
        connections.append(f"{a}.{p} -> {b}.{q}")
        driven.add((b, q))
    experiment = root.find("ssd:DefaultExperiment", NS)
    if experiment is None or experiment.get("stopTime") is None:
        raise ScenarioError([f"{where}: no stop time: DefaultExperiment stopTime is missing"])
    if float(experiment.get("startTime", "0")) != 0.0:
        raise ScenarioError(
            [f"{where} line {experiment.sourceline}: startTime must be 0 (the master starts at 0)"]
        )
    algorithm, step_s = "gauss-seidel", None
    master = root.find(f"ssd:Annotations/ssc:Annotation[@type='{MASTER_ANNOTATION}']/master", NS)
    if master is not None:
        algorithm = master.get("algorithm", algorithm)
        order = master.get("order", " ".join(order)).split()
        step_s = float(master.get("stepSize")) if master.get("stepSize") else None
    if step_s is None:  # SSP 1.0 has no step size: the smallest the FMUs suggest
        steps = [s for s in suggested_steps if s]
        if not steps:
            raise ScenarioError(
                [
                    (
                        f"{where}: no step size: no {MASTER_ANNOTATION} annotation with a stepSize, "
                        "and no FMU's DefaultExperiment has one"
                    )
                ]
            )
        step_s = min(steps)
    raw = {
        "name": root.get("name") or path.stem,
        "description": system.get("description", ""),
        "stop_time_s": float(experiment.get("stopTime")),
        "step_s": step_s,
        "algorithm": algorithm,
        "order": order,
        "connections": connections,
        "unconnected": [
            f"{n}.{i}" for n, names in inputs.items() for i in names if (n, i) not in driven
        ],
        "components": components,
    }
    return scenario_from_table(raw, path, text.decode("utf-8"))
