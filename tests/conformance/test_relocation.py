"""An FMU whose building environment is gone finds numpy, scipy and numba where it is told to
(fmu_runtime/environment.py), or fails fmi2Instantiate with one message saying what is missing
and how to point it elsewhere. Driven by the C host, in a process with no Python environment
of its own: nothing but the FMU's binary decides what its interpreter imports; and by FMPy's
simulate_fmu in an interpreter that has FMPy but not numba."""

from __future__ import annotations

import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from tests.conformance.test_c_host import host_binary  # noqa: F401 (the fixture)

# where a moved FMU's record of its building environment points: nothing
GONE_SITE_DIR = "/gone/lib/python3.11/site-packages"


def _moved(fmu: Path, tmp_path: Path) -> Path:
    """The FMU unpacked, its record of the building environment pointing at nothing."""
    folder = tmp_path / fmu.stem
    with zipfile.ZipFile(fmu) as archive:
        archive.extractall(folder)
    (folder / "resources" / "python_paths.txt").write_text(GONE_SITE_DIR + "\n")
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
    assert f"the environment that built this FMU: {GONE_SITE_DIR}" in message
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


# FMPy and what simulate_fmu imports, and nothing else: a host interpreter without numba
_FMPY_HOST_PACKAGES = ("fmpy", "lxml", "lark", "attr", "attrs", "msgpack", "numpy")

_SIMULATE = """
import json, sys
import numpy as np
from fmpy import simulate_fmu

said = []

def logger(environment, instance, status, category, message):
    said.append(message.decode(errors="replace"))

fmu, outputs, out = sys.argv[1], sys.argv[2].split(","), sys.argv[3]
result = simulate_fmu(
    fmu, stop_time=0.01, step_size=5e-4, output=outputs, debug_logging=True, logger=logger
)
np.save(out, np.column_stack([result[name] for name in ["time", *outputs]]))
print(json.dumps({"numba_on_host_path": any("numba" in p for p in sys.path), "said": said}))
"""


def _fmpy_host(tmp_path: Path) -> Path:
    """A folder holding (as links) FMPy and the packages it imports, from this environment."""
    import importlib.util

    folder = tmp_path / "fmpy-host"
    folder.mkdir(exist_ok=True)
    site_dirs = set()
    for name in _FMPY_HOST_PACKAGES:
        spec = importlib.util.find_spec(name)
        assert spec is not None and spec.submodule_search_locations, name
        package = Path(next(iter(spec.submodule_search_locations)))
        (folder / name).symlink_to(package)
        site_dirs.add(package.parent)
    for site_dir in site_dirs:  # the shared libraries numpy's wheel keeps beside it
        for libs in site_dir.glob("numpy.libs"):
            (folder / libs.name).symlink_to(libs)
    return folder


def _moved_fmu(fmu: Path, tmp_path: Path) -> Path:
    """A copy of the .fmu whose record of the building environment points at nothing."""
    import zipfile

    moved = tmp_path / fmu.name
    with zipfile.ZipFile(fmu) as source, zipfile.ZipFile(moved, "w", zipfile.ZIP_DEFLATED) as out:
        for item in source.infolist():
            data = source.read(item.filename)
            if item.filename == "resources/python_paths.txt":
                data = (GONE_SITE_DIR + "\n").encode()
            out.writestr(item, data)
    return moved


@pytest.mark.parametrize(
    ("name", "outputs"),
    [("WDPRPlant", "X[3],T[1]"), ("RBFAdaptivePD", "tau[1],z_hat[3]")],
)
def test_simulate_fmu_runs_an_fmu_whose_building_environment_is_gone_from_a_host_without_numba(
    fmu_paths, tmp_path, name, outputs
):
    """FMPy's own driver (its extraction into a folder of its own, its master) in the base
    interpreter with only FMPy's packages on its path (no numba, no site-packages), the FMU's
    recorded environment gone, and WDPR_FMU_PYTHON naming this environment: the FMU says it
    took its packages from there, and gives the numbers it gives here."""
    import json

    import numpy as np

    script = tmp_path / "simulate.py"
    script.write_text(_SIMULATE)
    base = Path(sys.base_prefix) / "bin" / f"python{sys.version_info[0]}.{sys.version_info[1]}"
    empty = tmp_path / "no-python-here"
    empty.mkdir()
    moved = _moved_fmu(fmu_paths[name], tmp_path)
    env = {
        "HOME": os.environ.get("HOME", "/root"),
        "PATH": str(empty),
        "PYTHONPATH": str(_fmpy_host(tmp_path)),
        "WDPR_FMU_PYTHON": sys.prefix,
    }
    away = subprocess.run(
        [str(base), "-S", str(script), str(moved), outputs, str(tmp_path / "away.npy")],
        capture_output=True,
        text=True,
        env=env,
        timeout=600,
    )
    assert away.returncode == 0, away.stderr[-3000:]
    report = json.loads(away.stdout.strip().splitlines()[-1])
    assert not report["numba_on_host_path"]
    assert any(
        "numpy, scipy and numba from" in line and "WDPR_FMU_PYTHON" in line
        for line in report["said"]
    ), report["said"]
    here = subprocess.run(
        [sys.executable, str(script), str(fmu_paths[name]), outputs, str(tmp_path / "here.npy")],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert here.returncode == 0, here.stderr[-3000:]
    away_rows, here_rows = np.load(tmp_path / "away.npy"), np.load(tmp_path / "here.npy")
    assert away_rows.shape[0] > 10
    np.testing.assert_array_equal(away_rows, here_rows)
