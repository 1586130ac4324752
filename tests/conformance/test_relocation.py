"""An FMU whose building environment is gone finds numpy, scipy and numba where it is told to
(fmu_runtime/environment.py), or fails fmi2Instantiate with one message saying what is missing
and how to point it elsewhere. Driven by the C host, in a process with no Python environment
of its own: nothing but the FMU's binary decides what its interpreter imports."""

from __future__ import annotations

import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from tests.conformance.test_c_host import host_binary  # noqa: F401 (the fixture)


def _moved(fmu: Path, tmp_path: Path) -> Path:
    """The FMU unpacked, its record of the building environment pointing at nothing."""
    folder = tmp_path / fmu.stem
    with zipfile.ZipFile(fmu) as archive:
        archive.extractall(folder)
    (folder / "resources" / "python_paths.txt").write_text("/gone/lib/python3.11/site-packages\n")
    return folder


def _host(host, folder: Path, tmp_path: Path, **env: str) -> subprocess.CompletedProcess:
    guid = (folder / "resources" / "fmu_guid.txt").read_text().strip()
    script = tmp_path / "script.txt"
    script.write_text("0\n1 3\n0.0 0.001\n0.001 0.001\n")
    empty = tmp_path / "no-python-here"
    empty.mkdir(exist_ok=True)
    clean = {"HOME": os.environ.get("HOME", "/root"), "PATH": str(empty), **env}
    return subprocess.run(
        [str(host), str(folder), folder.name, guid, str(script)],
        capture_output=True,
        text=True,
        env=clean,
        timeout=600,
    )


def _base_has_everything() -> bool:
    base = Path(sys.base_prefix) / "bin" / "python3"
    probe = "import numpy, scipy, numba"
    return subprocess.run([str(base), "-c", probe], capture_output=True).returncode == 0


@pytest.fixture
def moved(fmu_paths, tmp_path):
    return _moved(fmu_paths["WDPRPlant"], tmp_path)


@pytest.mark.skipif(_base_has_everything(), reason="the base installation itself has the packages")
def test_without_any_environment_instantiate_fails_naming_what_is_missing(
    host_binary,  # noqa: F811
    moved,
    tmp_path,
):
    result = _host(host_binary, moved, tmp_path)
    assert result.returncode != 0 and "fmi2Instantiate returned NULL" in result.stderr
    message = next(line for line in result.stderr.splitlines() if "fmi2Instantiate:" in line)
    assert "no Python environment with numpy, scipy, numba for this FMU's CPython 3.11" in message
    assert "the environment that built this FMU: /gone/lib/python3.11/site-packages" in message
    assert "python3 on PATH: no interpreter there" in message
    assert "set WDPR_FMU_PYTHON to an interpreter or environment" in message


@pytest.mark.parametrize("variable", ["WDPR_FMU_PYTHON", "VIRTUAL_ENV"])
def test_an_environment_named_by_the_documented_variables_is_used(
    host_binary,  # noqa: F811
    moved,
    tmp_path,
    variable,
):
    result = _host(host_binary, moved, tmp_path, **{variable: sys.prefix})
    assert result.returncode == 0, result.stderr[-2000:]
    assert len(result.stdout.split()) == 2  # an output after each of the two steps


def test_an_interpreter_of_another_minor_version_is_named_as_such(
    host_binary,  # noqa: F811
    moved,
    tmp_path,
):
    other = tmp_path / "bin" / "python3"
    other.parent.mkdir()
    other.write_text("#!/bin/sh\necho 3 99\n")
    other.chmod(0o755)
    result = _host(host_binary, moved, tmp_path, WDPR_FMU_PYTHON=str(tmp_path))
    said = result.stderr
    if "fmi2Instantiate returned NULL" in said:  # (the base installation may have everything)
        assert f"WDPR_FMU_PYTHON={tmp_path}: {other} is Python 3.99, not 3.11" in said
    else:
        pytest.skip("the base installation has the packages: the next candidate was used")
