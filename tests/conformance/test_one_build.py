"""Two FMUs built from different sources in one process: the second refuses at instantiation,
naming the package and the file that differ; two FMUs of one build share the process."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
HOST = textwrap.dedent("""
    import sys
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    for path in sys.argv[1:]:
        md = read_model_description(path)
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), modelIdentifier=md.coSimulation.modelIdentifier,
                        instanceName=md.modelName)
        try:
            fmu.instantiate(loggingOn=True)
        except Exception as exc:
            print("REFUSED", md.modelName, exc, flush=True)
            continue
        print("INSTANTIATED", md.modelName, flush=True)
""")


def _load_in_one_process(*fmus: Path) -> str:
    out = subprocess.run(
        [sys.executable, "-c", HOST, *map(str, fmus)], capture_output=True, text=True, timeout=300
    )
    assert out.returncode == 0, out.stdout + out.stderr
    return out.stdout


@pytest.fixture(scope="module")
def other_build(tmp_path_factory) -> Path:
    """The plant FMU built from a copy of the sources with one comment more in wdpr/params.py."""
    copy = tmp_path_factory.mktemp("other-revision")
    for package in (
        "wdpr",
        "fmu_runtime",
        "plant_fmu",
        "controller_fmu",
        "trajectory_fmu",
        "disturbance_fmu",
    ):
        shutil.copytree(
            REPO / package, copy / package, ignore=shutil.ignore_patterns("__pycache__")
        )
    params = copy / "wdpr" / "params.py"
    params.write_text(params.read_text() + "# another revision\n")
    build = subprocess.run(
        [
            sys.executable,
            "-c",
            (
                "from pathlib import Path; from fmu_runtime.build_all import build_all; "
                "print(*build_all(Path('dist')))"
            ),
        ],
        cwd=copy,
        env={**os.environ, "PYTHONPATH": str(copy)},
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert build.returncode == 0, build.stderr
    return copy / "dist" / "WDPRPlant.fmu"


def test_an_fmu_of_another_build_refuses_to_run_on_the_code_already_loaded(fmu_paths, other_build):
    out = _load_in_one_process(fmu_paths["WDPRPlant"], other_build)
    lines = [line for line in out.splitlines() if not line.startswith("[OK]")]  # (info lines)
    assert lines[0] == "INSTANTIATED WDPRPlant" and any(
        line.startswith("REFUSED WDPRPlant") for line in lines
    ), out
    assert (
        "this FMU's wdpr" in out and "params.py differs" in out and "separate processes" in out
    ), out


def test_two_fmus_of_one_build_share_a_process(fmu_paths):
    out = _load_in_one_process(fmu_paths["RBFAdaptivePD"], fmu_paths["WDPRPlant"])
    assert out.count("INSTANTIATED") == 2 and "REFUSED" not in out, out
