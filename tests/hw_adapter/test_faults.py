"""Each injected fault stops the run like a careful lab program: motors killed, log complete,
a clear message, a non-zero exit status."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from orchestrator.log.reader import read_run
from tests.orchestrator.conftest import short_scenario

REPO = Path(__file__).resolve().parents[2]
FAULTS = {
    "amplifier": ('{ kind = "amplifier", motor = 3, at_s = 0.02 }', "motor 3: amplifier fault"),
    # bit 23 of a 24-bit encoder flips: more counts than 6000 rpm can turn in one tick
    # the glitch plus the tick's own motion
    "encoder_glitch": (
        '{ kind = "encoder_glitch", motor = 2, counts = 8388608, at_s = 0.02 }',
        "motor 2: encoder jumped",
    ),
    "following_error": (
        '{ kind = "following_error", motor = 5, at_s = 0.02 }',
        "motor 5: fatal following error",
    ),
    # lock-step's limit is 0.5 s
    "slow": ('{ kind = "slow", ms = 800, at_s = 0.02 }', "reply took"),
    "drop": ('{ kind = "drop", at_s = 0.02 }', "connection lost or unusable"),
}


@pytest.mark.parametrize("kind", sorted(FAULTS))
def test_injected_fault_stops_the_run_cleanly(built_fmus, tmp_path, kind):
    fault, expected = FAULTS[kind]
    scenario = short_scenario(
        tmp_path,
        "prototype-1dof-pmac",
        built_fmus,
        stop_time_s=0.1,
        **{'geometry = "feasible"\n': f'geometry = "feasible"\nfaults = [{fault}]\n'},
    )
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "orchestrator.commands.cli",
            "run",
            str(scenario),
            "--variant",
            "lockstep",
            "--out",
            str(tmp_path / "out"),
            "--quiet",
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 3, result.stdout + result.stderr
    assert "STOPPED: plant:" in result.stdout and expected in result.stdout, result.stdout
    run = read_run(tmp_path / "out" / "run.mcap")
    assert run.complete and run.metadata["outcome"]["status"] == "failed"
    # the motors were killed and that was read back, over a new connection after a drop
    assert run.metadata["component.plant"]["motors"].startswith("killed: all 8 amplifiers off"), (
        run.metadata
    )
    assert "plant: motors killed: all 8 amplifiers off" in result.stdout
    t = run.topics["/plant/state"]["t"]
    assert 0.015 < t[-1] < 0.03  # stopped at the fault, not before and not much after
    assert json.loads((tmp_path / "out" / "metrics.json").read_text())["stopped_early"]
