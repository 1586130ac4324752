"""Build an FMU from a slave script: pythonfmu packs the Python side, we add the C layer.

1. compile ``pyfmi2.c``, ``pyfmi2_values.c``, ``pyfmi2_plans.c`` and ``pyfmi2_step.c`` against the
   FMI 2.0 headers that FMPy ships and the libpython of the running interpreter (linked by path,
   with a RUNPATH, so no LD_PRELOAD is ever needed);
2. ``pythonfmu.FmuBuilder`` writes the FMU with the slave, the ``wdpr`` core and this runtime
   as resources;
3. the archive is rewritten: our binary replaces pythonfmu's (the Windows one is dropped, as the
   C layer is built for this platform only), the model description gets units, ranges and a
   complete ModelStructure, and the resources record where the interpreter lives.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import sysconfig
import tempfile
import uuid
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import fmpy
from pythonfmu import FmuBuilder

from fmu_runtime.entry import GUID_FILE, PYTHON_PATHS_FILE
from fmu_runtime.variables import Causality, Var

HERE = Path(__file__).parent
REPO = HERE.parent
C_SOURCES = [
    HERE / "pyfmi2.c",
    HERE / "pyfmi2_values.c",
    HERE / "pyfmi2_plans.c",
    HERE / "pyfmi2_step.c",
]
PLATFORM = "linux64"
# in resources/: the digest of what the FMU was built from
SOURCES_FILE = "wdpr_build_inputs.sha256"
_NOT_SOURCES = {".pyc", ".nbi", ".nbc"}  # compiled caches, which the build does not depend on


class BuildError(RuntimeError):
    pass


def libpython() -> tuple[Path, str]:
    """(directory, library name) of the running interpreter's shared libpython."""
    if not sysconfig.get_config_var("Py_ENABLE_SHARED"):
        raise BuildError(
            f"{sys.executable} has no shared libpython (built without --enable-shared); "
            "the FMU binary must link one"
        )
    libdir = Path(sysconfig.get_config_var("LIBDIR"))
    name = sysconfig.get_config_var("INSTSONAME") or sysconfig.get_config_var("LDLIBRARY")
    if not (libdir / name).exists():
        raise BuildError(f"libpython {libdir / name} not found")
    return libdir, name


def compile_c_layer(out: Path) -> Path:
    libdir, name = libpython()
    headers = Path(fmpy.__file__).parent / "c-code"
    cmd = [
        "cc",
        "-shared",
        "-fPIC",
        "-O2",
        "-Wall",
        "-Wextra",
        "-Werror",
        "-o",
        str(out),
        *map(str, C_SOURCES),
        f"-I{headers}",
        f"-I{sysconfig.get_paths()['include']}",
        f"-L{libdir}",
        f"-l:{name}",
        f"-Wl,-rpath,{libdir}",
        "-Wl,--no-undefined",
        "-lpthread",
        "-ldl",
        "-lm",
        f'-DWDPR_LIBPYTHON="{libdir / name}"',
    ]
    result = subprocess.run(cmd, capture_output=True, text=True)
    if result.returncode != 0:
        raise BuildError(
            f"compiling {[c.name for c in C_SOURCES]} failed:\n{' '.join(cmd)}\n{result.stderr}"
        )
    return out


# The vendor annotation that lists each String parameter's values (<StringParameters><Choices
# variable="..." values="a b"/>...), read by orchestrator.cosim.fmu_component to refuse a bad value
# before a run starts.
VENDOR_TOOL = "wdpr-cosim"


def _child(root: ET.Element, tag: str) -> ET.Element:
    """``root``'s child ``tag``, which pythonfmu's model description always has."""
    child = root.find(tag)
    if child is None:
        raise ValueError(f"the model description pythonfmu wrote has no <{tag}>")
    return child


def _patch_model_description(xml: bytes, table: list[Var], guid: str) -> bytes:
    root = ET.fromstring(xml)
    root.set("guid", guid)
    by_name = {v.name: v for v in table}
    units = sorted({v.unit for v in table if v.unit})
    model_variables = _child(root, "ModelVariables")
    if units:
        defs = ET.Element("UnitDefinitions")
        for u in units:
            ET.SubElement(defs, "Unit", name=u)
        root.insert(list(root).index(_child(root, "CoSimulation")) + 1, defs)  # schema order
    outputs = []
    for index, sv in enumerate(model_variables.findall("ScalarVariable"), start=1):
        var = by_name[sv.get("name", "")]
        typed = sv[0]
        if var.unit:
            typed.set("unit", var.unit)
        if var.min is not None:
            typed.set("min", repr(float(var.min)))
        if var.max is not None:
            typed.set("max", repr(float(var.max)))
        if var.causality == Causality.output:
            outputs.append(index)
    choices = [v for v in table if v.choices]
    if choices:  # schema order: VendorAnnotations come just before ModelVariables
        vendor = ET.Element("VendorAnnotations")
        tool = ET.SubElement(vendor, "Tool", name=VENDOR_TOOL)
        listed = ET.SubElement(tool, "StringParameters")  # a Tool holds one element: this
        for v in choices:
            ET.SubElement(listed, "Choices", variable=v.name, values=" ".join(v.choices or ()))
        root.insert(list(root).index(model_variables), vendor)
    structure = _child(root, "ModelStructure")
    for child in list(structure):
        structure.remove(child)
    for tag in ("Outputs", "InitialUnknowns"):
        node = ET.SubElement(structure, tag)
        for index in outputs:
            ET.SubElement(node, "Unknown", index=str(index))
    co = _child(root, "CoSimulation")
    co.set("needsExecutionTool", "false")
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def content_guid(archive: zipfile.ZipFile, binary: bytes, table: list[Var]) -> str:
    """A GUID that changes exactly when the FMU's content does (not its build date), so that a
    rebuild of unchanged sources reuses an extracted folder and its compiled-kernel cache."""
    digest = hashlib.sha256(binary)
    for name in sorted(archive.namelist()):
        if name.startswith("resources/") or name == "modelDescription.xml":
            digest.update(name.encode())
            if name.startswith("resources/"):
                digest.update(archive.read(name))
    digest.update(repr(table).encode())
    return "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, "wdpr-cosim:" + digest.hexdigest())) + "}"


def project_folders(script: Path) -> list[Path]:
    """The folders an FMU packs: the slave's own, the ``wdpr`` core and this runtime."""
    return [REPO / "wdpr", REPO / "fmu_runtime", script.parent]


# (every source's path, mtime and size) -> its digest, for this process
_DIGESTS: dict[tuple, str] = {}


def build_inputs_digest(script: Path) -> str:
    """Digest of everything an FMU built from ``script`` depends on: the files of its project
    folders (the C layer is one of them) and the interpreter it links and records. Remembered
    for as long as no source's modification time or size changes (a sweep asks once a run; the
    files' stat is a tenth of reading and hashing them)."""
    sources = [
        path
        for folder in project_folders(script)
        for path in sorted(folder.rglob("*"))
        if path.is_file() and "__pycache__" not in path.parts and path.suffix not in _NOT_SOURCES
    ]
    key = tuple((str(path), (st := path.stat()).st_mtime_ns, st.st_size) for path in sources)
    if key in _DIGESTS:
        return _DIGESTS[key]
    digest = hashlib.sha256(
        f"{sys.version}\0{sys.base_prefix}\0{sysconfig.get_paths()['purelib']}\0".encode()
    )
    for path in sources:
        digest.update(str(path.relative_to(REPO)).encode() + b"\0" + path.read_bytes() + b"\0")
    _DIGESTS[key] = digest.hexdigest()
    return _DIGESTS[key]


def is_current(fmu: Path, script: Path) -> bool:
    """Whether ``fmu`` was built from the sources and interpreter that would build it now."""
    try:
        with zipfile.ZipFile(fmu) as archive:
            recorded = archive.read(f"resources/{SOURCES_FILE}").decode().strip()
    except (OSError, KeyError, zipfile.BadZipFile):
        return False
    return recorded == build_inputs_digest(script)


def build_fmu(
    script: Path, table: list[Var], dest_dir: Path, documentation: Path | None = None
) -> Path:
    """Build ``<class name>.fmu`` from ``script`` into ``dest_dir``; returns its path."""
    dest_dir.mkdir(parents=True, exist_ok=True)
    inputs = build_inputs_digest(script)  # before building: an edit during the build makes it stale
    with tempfile.TemporaryDirectory(prefix="wdpr_fmu_") as tmp_name:
        tmp = Path(tmp_name)
        binary = compile_c_layer(tmp / "layer.so")
        packed = FmuBuilder.build_FMU(
            script,
            dest=tmp,
            project_files=project_folders(script),
            documentation_folder=documentation,
            needsExecutionTool=False,
            canHandleVariableCommunicationStepSize=True,
            canGetAndSetFMUstate=True,
            canSerializeFMUstate=True,
        )
        model_id = packed.stem
        out = dest_dir / packed.name
        # its own: another process may be building it too
        partial = out.with_suffix(f".fmu.{os.getpid()}.part")
        with (
            zipfile.ZipFile(packed) as src,
            zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as dst,
        ):
            guid = content_guid(src, binary.read_bytes(), table)
            for item in src.infolist():
                if item.filename.startswith("binaries/"):
                    continue
                data = src.read(item)
                if item.filename == "modelDescription.xml":
                    data = _patch_model_description(data, table, guid)
                dst.writestr(item.filename, data)
            dst.write(binary, f"binaries/{PLATFORM}/{model_id}.so")
            dst.writestr(f"resources/{GUID_FILE}", guid + "\n")
            dst.writestr(f"resources/{SOURCES_FILE}", inputs + "\n")
            dst.writestr("resources/python_home.txt", sys.base_prefix + "\n")
            site_dirs = dict.fromkeys(
                [sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]]
            )
            dst.writestr(f"resources/{PYTHON_PATHS_FILE}", "\n".join(site_dirs) + "\n")
        # atomic: a process beside this one sees the old FMU or the new, never half
        os.replace(partial, out)
    return out
