"""The report's figures drawn by forked processes (orchestrator.report.figure_processes): the
same files as in one process, a failed child's part drawn here, and no numba where they draw."""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
import textwrap

import pytest

from orchestrator.cosim.run import run_scenario
from orchestrator.cosim.scenario import load_scenario
from orchestrator.log.reader import read_run
from orchestrator.log.writer_process import join_exited_writers
from orchestrator.report import figure_processes
from orchestrator.report.figure_processes import FigureWorker, can_fork
from orchestrator.report.figures import first_half, second_half, write_figures
from orchestrator.report.metrics import compute_metrics
from tests.orchestrator.conftest import short_scenario


@pytest.fixture(scope="module")
def paper_log(built_fmus, tmp_path_factory):
    folder = tmp_path_factory.mktemp("figures")
    scenario = load_scenario(short_scenario(folder, "paper-6dof", built_fmus, stop_time_s=0.3))
    return run_scenario(scenario, folder / "run.mcap").mcap_path


def _forking_allowed() -> None:
    join_exited_writers()  # the fixture's run leaves a thread until its writer exits
    if not can_fork():
        pytest.skip("this test process runs other threads: nothing is forked")


def _contents(paths) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in paths}


def test_the_early_worker_draws_byte_for_byte_what_one_process_draws(paper_log, tmp_path):
    _forking_allowed()
    with FigureWorker() as worker:
        assert worker.child is not None
        run = read_run(paper_log)
        compute_metrics(run)
        drawn = worker.draw(run, tmp_path / "worker")
    alone = read_run(paper_log)
    (tmp_path / "here").mkdir()
    here = sorted(first_half(alone, tmp_path / "here") + second_half(alone, tmp_path / "here"))
    assert [p.name for p in drawn] == [p.name for p in here]
    assert [p.name[:5] for p in drawn] == [f"fig{n:02d}" for n in range(6, 14)]  # section 5's
    assert _contents(drawn) == _contents(here)
    assert write_figures(alone, tmp_path / "two") and _contents(
        sorted((tmp_path / "two").glob("*.png"))
    ) == _contents(sorted(here))


def test_a_spare_worker_that_no_report_takes_is_ended_and_reaped(tmp_path):
    """The report command forks its worker before parsing its arguments; a report that stops
    there (a missing log) ends it: exit 2, and the child neither left running nor a zombie."""
    from orchestrator.commands.cli import main

    _forking_allowed()
    forked = []
    start = figure_processes.start_spare

    def recorded() -> None:
        start()
        forked.extend(w.child.pid for w in figure_processes._spare if w.child is not None)

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(figure_processes, "start_spare", recorded)
        assert main(["report", str(tmp_path / "missing.mcap")]) == 2
    assert len(forked) == 1 and not figure_processes._spare
    with pytest.raises(ChildProcessError):
        os.waitpid(forked[0], os.WNOHANG)


def test_a_worker_that_fails_leaves_the_figures_to_this_process(paper_log, tmp_path, monkeypatch):
    _forking_allowed()

    def broken(request_fd):
        raise RuntimeError("the child cannot draw")

    monkeypatch.setattr(figure_processes, "_wait_for_run", broken)
    drawn_here = []
    with FigureWorker() as worker:  # forked with the broken wait
        draw = figure_processes._draw
        monkeypatch.setattr(
            figure_processes, "_draw", lambda *a: drawn_here.append(a[0]) or draw(*a)
        )
        run = read_run(paper_log)
        written = worker.draw(run, tmp_path)
    assert drawn_here == ["write_figures"]
    assert {p.name for p in written} == {p.name for p in tmp_path.glob("*.png")}
    assert len(written) == 8


def test_a_worker_given_no_run_exits_without_drawing_and_is_reaped(tmp_path):
    _forking_allowed()
    with FigureWorker() as worker:
        assert worker.child is not None
        pid = worker.child.pid
    with pytest.raises(ChildProcessError):
        os.waitpid(pid, os.WNOHANG)
    assert not list(tmp_path.iterdir())


def test_the_metrics_series_travel_with_the_run_and_are_computed_once(paper_log):
    run = read_run(paper_log)
    compute_metrics(run)
    assert {"compensation_series", "motor_speed_reference", "reference_amplitude"} <= set(
        run.derived
    )
    first = run.derived["motor_speed_reference"]
    compute_metrics(run)
    assert run.derived["motor_speed_reference"] is first
    assert set(pickle.loads(pickle.dumps(run)).derived) == set(run.derived)


def _report_recording(tmp_path, log, out, fact: str, *options: str):
    """`wdpr-cosim report` of ``log`` into ``out`` in a fresh process, each process that draws
    (the early worker, its child) writing its part and ``fact`` (a Python expression) once it
    has drawn: (the finished process, those lines sorted)."""
    seen = tmp_path / "seen"
    probe = textwrap.dedent(
        f"""
        import sys
        import orchestrator.report.figure_processes as fp
        draw = fp._draw
        def watched(part, run, folder, every):
            written = draw(part, run, folder, every)
            with open({str(seen)!r}, "a") as f:
                f.write(f"{{part}} {{{fact}}}\\n")
            return written
        fp._draw = watched
        from orchestrator.commands.cli import main
        sys.exit(main(["report", {str(log)!r}, "--out", {str(out)!r}, *{list(options)!r}]))
        """
    )
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return done, sorted(seen.read_text().splitlines())


def test_the_report_command_draws_in_processes_that_never_load_numba(paper_log, tmp_path):
    """The point of the early worker: the figures are drawn where numba was never imported (it
    is, meanwhile, in the process that reads the log)."""
    done, seen = _report_recording(tmp_path, paper_log, tmp_path / "out", "'numba' in sys.modules")
    drawn = len(list((tmp_path / "out").glob("*.png")))
    assert drawn == 8 and f"and {drawn} figures" in done.stdout
    # the early worker drew with write_figures, and its own child the second half
    assert seen == ["second_half False", "write_figures False"]


def test_no_figures_writes_the_metrics_and_summary_without_loading_matplotlib(paper_log, tmp_path):
    """`report --no-figures`: metrics.json equal to the full report's, the same summary, no PNG,
    and neither matplotlib nor a figure process in it."""
    probe = textwrap.dedent(
        f"""
        import os, sys
        from orchestrator.commands.cli import main
        code = main(["report", {str(paper_log)!r}, "--out", {str(tmp_path / "bare")!r}, "--no-figures"])
        print("matplotlib loaded:", "matplotlib" in sys.modules)
        sys.exit(code)
        """
    )
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert "matplotlib loaded: False" in done.stdout
    assert "and no figures (--no-figures)" in done.stdout
    assert not list((tmp_path / "bare").glob("*.png"))
    command = ["report", str(paper_log), "--out", str(tmp_path / "full")]
    full = subprocess.run(
        [sys.executable, "-m", "orchestrator.commands.cli", *command],
        capture_output=True,
        text=True,
    )
    assert full.returncode == 0, full.stderr
    assert (tmp_path / "bare" / "metrics.json").read_bytes() == (
        tmp_path / "full" / "metrics.json"
    ).read_bytes()
    summary = [
        line for line in done.stdout.splitlines() if not line.startswith(("wrote", "matplotlib"))
    ]
    assert summary and summary == [
        line for line in full.stdout.splitlines() if not line.startswith("wrote")
    ]


def test_the_report_prints_its_claims_before_it_draws_the_figures(
    paper_log, tmp_path, monkeypatch, capsys
):
    """The summary comes as soon as the metrics are written: the figures, most of the report's
    time, are drawn after it (here all in this process, to see what was printed by then)."""
    from orchestrator.commands.cli import main
    from orchestrator.report import figures

    printed_by_then = []
    original = figures.write_figures

    def watched(run, folder, every):
        printed_by_then.append(capsys.readouterr().out)
        return original(run, folder, every)

    monkeypatch.setattr(figure_processes, "can_fork", lambda: False)
    monkeypatch.setattr(figures, "write_figures", watched)
    assert main(["report", str(paper_log), "--out", str(tmp_path / "out")]) == 0
    assert len(printed_by_then) == 1 and "claims:" in printed_by_then[0]
    assert "wrote" not in printed_by_then[0]
    assert "wrote" in capsys.readouterr().out


def test_the_worker_loads_matplotlib_without_set_docstrings_and_draws_the_same_bytes(
    paper_log, tmp_path
):
    """The report command's worker skips the docstrings and signatures matplotlib writes for
    each artist class's ``set`` (half its import): its figures, all 15, are byte-identical to
    those this process draws with matplotlib as it comes, and matplotlib here keeps its
    docstrings."""
    from matplotlib.lines import Line2D

    _, seen = _report_recording(
        tmp_path,
        paper_log,
        tmp_path / "worker",
        "sys.modules['matplotlib.lines'].Line2D.set.__doc__ is None",
        "--all-figures",
    )
    assert seen == ["second_half True", "write_figures True"]  # and the worker's own child
    assert Line2D.set.__doc__ and "linewidth" in Line2D.set.__doc__
    run = read_run(paper_log)
    (tmp_path / "here").mkdir()
    halves = [half(run, tmp_path / "here", True) for half in (first_half, second_half)]
    here = sorted(halves[0] + halves[1])
    assert len(here) == 15  # both sections' figures
    assert _contents(sorted((tmp_path / "worker").glob("*.png"))) == _contents(here)
