"""Which figures a report draws: those of the paper's section whose claims judge the run
(Figures 6-13 for eq. (36), 17-23 for the prototype's trajectory), both sections' with
``--all-figures`` or for a run of neither."""

from __future__ import annotations

import io
from contextlib import redirect_stdout

import pytest

from orchestrator.cosim.run import run_scenario
from orchestrator.cosim.scenario import load_scenario
from orchestrator.log.reader import RunData, read_run
from orchestrator.log.writer_process import join_exited_writers
from orchestrator.report.figures import drawn_sections, write_figures
from orchestrator.report.metrics import compute_metrics
from tests.orchestrator.conftest import short_scenario

SIMULATION = [f"fig{n:02d}" for n in range(6, 14)]
PROTOTYPE = [f"fig{n:02d}" for n in range(17, 24)]


def _run_of(trajectory: str | None) -> RunData:
    attachments = {}
    if trajectory is not None:
        scenario = f'[components.trajectory]\ntype = "trajectory"\ntrajectory = "{trajectory}"\n'
        attachments["scenario.toml"] = scenario.encode()
    return RunData(topics={}, metadata={}, attachments=attachments, complete=True)


@pytest.mark.parametrize(
    ("trajectory", "every", "sections"),
    [
        ("paper-6dof", False, ["simulation"]),
        ("prototype-1dof", False, ["prototype"]),
        ("paper-6dof", True, ["simulation", "prototype"]),
        (None, False, ["simulation", "prototype"]),  # no trajectory block: judged by neither
    ],
)
def test_the_sections_drawn_follow_the_claims_that_judge_the_run(trajectory, every, sections):
    assert drawn_sections(_run_of(trajectory), every) == sections


def _names(paths) -> list[str]:
    return [p.name[:5] for p in paths]


def test_a_prototype_run_draws_figures_17_to_23_and_with_every_both_sections(built_fmus, tmp_path):
    scenario = load_scenario(
        short_scenario(tmp_path, "prototype-1dof", built_fmus, stop_time_s=0.1)
    )
    run = read_run(run_scenario(scenario, tmp_path / "run.mcap").mcap_path)
    join_exited_writers()
    compute_metrics(run)
    assert _names(write_figures(run, tmp_path / "section")) == PROTOTYPE
    assert _names(write_figures(run, tmp_path / "every", every=True)) == sorted(
        SIMULATION + PROTOTYPE
    )
    for name in PROTOTYPE:  # the same figure either way
        [one] = (tmp_path / "section").glob(name + "*")
        assert one.read_bytes() == (tmp_path / "every" / one.name).read_bytes()


def test_the_report_commands_all_figures_option_draws_both_sections(built_fmus, tmp_path):
    from orchestrator.commands.cli import main

    scenario = load_scenario(short_scenario(tmp_path, "paper-6dof", built_fmus, stop_time_s=0.1))
    log = run_scenario(scenario, tmp_path / "run.mcap").mcap_path
    join_exited_writers()
    printed = io.StringIO()
    with redirect_stdout(printed):
        assert main(["report", str(log), "--out", str(tmp_path / "all"), "--all-figures"]) == 0
        assert main(["report", str(log), "--out", str(tmp_path / "default")]) == 0
    assert _names(sorted((tmp_path / "all").glob("*.png"))) == sorted(SIMULATION + PROTOTYPE)
    assert _names(sorted((tmp_path / "default").glob("*.png"))) == SIMULATION
    assert "and 15 figures" in printed.getvalue() and "and 8 figures" in printed.getvalue()
