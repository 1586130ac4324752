"""The report finds the trajectory of a run whose trajectory is an FMU (as in an SSP package)."""

from __future__ import annotations

import json

from orchestrator.log.reader import RunData
from orchestrator.report.metrics import reference_amplitude, trajectory_spec


def _run(parameters: dict) -> RunData:
    return RunData({}, {"parameters": {"trajectory": json.dumps(parameters)}}, {}, True)


def test_a_trajectory_fmus_parameters_give_the_trajectory_and_the_amplitudes_it_takes():
    run = _run(
        {
            "trajectory": "prototype-1dof",
            "translation_amplitude_m": 0.1,
            "attitude_amplitude_rad": 0.3,  # the FMU has it; this trajectory does not
        }
    )
    assert trajectory_spec(run) == {
        "trajectory": "prototype-1dof",
        "amplitudes": {"translation_amplitude_m": 0.1},
    }
    amplitude, _ = reference_amplitude(run)
    assert amplitude[0] == 0.1 and not amplitude[1:].any()
