"""What the C layer calls: make the slave instance, and describe a Python exception.

One build per interpreter. Every FMU of this project runs in the Python interpreter of the
process that loads it, and an interpreter has one module of each name: the second of two FMUs
in one process would run the first one's ``wdpr``, ``fmu_runtime`` and slave package. When
those are the same sources (two FMUs of one build, or the orchestrator, whose own packages are
the ones the FMUs were built from) nothing is wrong. When they differ, :func:`check_one_build`
refuses the instantiation, saying which package differs and from where each was loaded, rather
than let an FMU run code it did not ship.
"""

from __future__ import annotations

import importlib
import inspect
import sys
import traceback
from pathlib import Path
from types import TracebackType
from typing import Any

from fmu_runtime.environment import use_environment
from fmu_runtime.errors import FmiCallError

PYTHON_PATHS_FILE = "python_paths.txt"  # site directories of the interpreter that built the FMU
GUID_FILE = "fmu_guid.txt"
MODULE_FILE = "slavemodule.txt"  # written by pythonfmu's builder


# what a package's behaviour depends on (data included, caches not)
PACKAGE_FILES = ("*.py", "*.toml")


def first_difference(ours: Path, theirs: Path) -> str | None:
    """The first file this FMU ships in package ``ours`` that the loaded package ``theirs`` lacks
    or has otherwise, or None. (The loaded one may have more: an installed package has its
    tests, an FMU's copy does not.)"""
    for pattern in PACKAGE_FILES:
        for path in sorted(ours.rglob(pattern)):
            if "__pycache__" in path.parts:
                continue
            other = theirs / path.relative_to(ours)
            if not other.is_file() or other.read_bytes() != path.read_bytes():
                return str(path.relative_to(ours))
    return None


def check_one_build(resources: Path) -> None:
    """Refuse an FMU whose packages differ from those of the same name already loaded here."""
    for ours in sorted(p.parent for p in resources.glob("*/__init__.py")):
        loaded = sys.modules.get(ours.name)
        where = getattr(loaded, "__file__", None)
        if where is None:
            continue
        theirs = Path(where).resolve().parent
        differs = None if theirs == ours.resolve() else first_difference(ours, theirs)
        if differs is None:
            continue
        raise FmiCallError(
            f"fmi2Instantiate: this FMU's {ours.name} ({ours}) is not the {ours.name} already loaded in "
            f"this process ({theirs}; {differs} differs): two FMUs built from different sources cannot "
            "share one Python interpreter; load them in separate processes, or build both from the same "
            "sources"
        )


def create(resources: str, instance_name: str, guid: str) -> Any:
    folder = Path(resources)
    check_one_build(folder)
    paths = folder / PYTHON_PATHS_FILE
    recorded = [
        line.strip()
        for line in (paths.read_text().splitlines() if paths.exists() else [])
        if line.strip()
    ]
    used = use_environment(recorded)
    expected = (folder / GUID_FILE).read_text().strip()
    if guid != expected:
        raise FmiCallError(
            f"fmi2Instantiate: fmuGUID {guid!r} does not match this FMU ({expected!r})"
        )
    from fmu_runtime.slave_base import ArraySlave

    module = importlib.import_module((folder / MODULE_FILE).read_text().strip())
    classes = [
        c
        for _, c in inspect.getmembers(module, inspect.isclass)
        if issubclass(c, ArraySlave) and c is not ArraySlave
    ]
    if len(classes) != 1:
        raise FmiCallError(
            f"fmi2Instantiate: {module.__name__} must define one slave class, found {classes}"
        )
    slave = classes[0](instance_name=instance_name, resources=resources)
    slave.log(f"fmi2Instantiate: numpy, scipy and numba from {used}", category="logAll")
    return slave


def describe_exception(
    function: str,
    exc_type: type[BaseException] | None,
    exc: BaseException | None,
    tb: TracebackType | None,
) -> str:
    if isinstance(exc, FmiCallError):
        return str(exc)
    detail = "".join(traceback.format_exception(exc_type, exc, tb)).rstrip()
    name = exc_type.__name__ if exc_type is not None else "exception"
    return f"{function}: internal error {name}: {exc}\n{detail}"
