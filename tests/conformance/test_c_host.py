"""An FMU "for external tools" must load in a C host: compile one, run each FMU, compare with FMPy."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import fmpy
import numpy as np
import pytest

from tests.conformance.harness import Loaded

HOST_SOURCE = Path(__file__).parent / "c_host" / "fmu_host.c"
SECONDS = 1.0


@pytest.fixture(scope="session")
def host_binary(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("c_host") / "fmu_host"
    headers = Path(fmpy.__file__).parent / "c-code"
    subprocess.run(
        ["cc", "-O2", "-Wall", "-Werror", f"-I{headers}", "-o", str(out), str(HOST_SOURCE), "-ldl"],
        check=True,
        capture_output=True,
        text=True,
    )
    return out


def test_c_host_loads_each_fmu_without_preload_and_matches_fmpy(case, host_binary, tmp_path):
    c, path = case
    reference = Loaded(path, "fmpy").instantiate().init()
    steps = int(round(SECONDS / c.step_s))
    memo: dict = {}
    script_rows, t = [], 0.0
    expected = []
    outs = reference.outputs()
    for _ in range(steps):  # drive FMPy and record the very inputs it got
        values = c.inputs(reference, t, memo)
        script_rows.append(f"{t!r} {c.step_s!r} " + " ".join(repr(v) for v in values.values()))
        expected.append(run_one(reference, values, t, c.step_s, outs))
        t += c.step_s
    in_names = list(values)
    script = tmp_path / "script.txt"
    script.write_text(
        "\n".join(
            [
                f"{len(in_names)} " + " ".join(map(str, reference.refs(in_names))),
                f"{len(outs)} " + " ".join(map(str, reference.refs(outs))),
                *script_rows,
            ]
        )
        + "\n"
    )
    env = {
        k: v for k, v in os.environ.items() if k not in ("LD_PRELOAD", "PYTHONPATH", "PYTHONHOME")
    }
    result = subprocess.run(
        [
            str(host_binary),
            str(reference.folder),
            reference.md.coSimulation.modelIdentifier,
            reference.md.guid,
            str(script),
        ],
        capture_output=True,
        text=True,
        env=env,
        timeout=600,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    got = np.loadtxt(result.stdout.splitlines())
    np.testing.assert_allclose(got, np.array(expected), rtol=0, atol=1e-9)
    reference.close()


def run_one(inst, values, t, h, outs):
    inst.fmu.setReal(inst.refs(values), list(values.values()))
    inst.fmu.doStep(t, h)
    return inst.fmu.getReal(inst.refs(outs))
