"""What the C layer calls: make the slave instance, and describe a Python exception."""

from __future__ import annotations

import importlib
import inspect
import site
import sys
import traceback
from pathlib import Path

from .errors import FmiCallError

PYTHON_PATHS_FILE = "python_paths.txt"  # site directories of the interpreter that built the FMU
GUID_FILE = "fmu_guid.txt"
MODULE_FILE = "slavemodule.txt"  # written by pythonfmu's builder


def create(resources: str, instance_name: str, guid: str):
    folder = Path(resources)
    paths = folder / PYTHON_PATHS_FILE
    if paths.exists():
        for line in paths.read_text().splitlines():
            if line.strip() and line.strip() not in sys.path:
                site.addsitedir(line.strip())
    expected = (folder / GUID_FILE).read_text().strip()
    if guid != expected:
        raise FmiCallError(f"fmi2Instantiate: fmuGUID {guid!r} does not match this FMU ({expected!r})")
    from .slave_base import ArraySlave

    module = importlib.import_module((folder / MODULE_FILE).read_text().strip())
    classes = [c for _, c in inspect.getmembers(module, inspect.isclass) if issubclass(c, ArraySlave) and c is not ArraySlave]
    if len(classes) != 1:
        raise FmiCallError(f"fmi2Instantiate: {module.__name__} must define one slave class, found {classes}")
    return classes[0](instance_name=instance_name, resources=resources)


def describe_exception(function: str, exc_type, exc, tb) -> str:
    if isinstance(exc, FmiCallError):
        return str(exc)
    detail = "".join(traceback.format_exception(exc_type, exc, tb)).rstrip()
    return f"{function}: internal error {exc_type.__name__}: {exc}\n{detail}"
