"""SCHED_FIFO for the servo loop and the tick loop: what is refused, and why, and that it is given back."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import pytest

from component_api.errors import ScenarioError
from fmu_runtime.build import REPO
from hw_adapter import realtime_priority
from hw_adapter.realtime_priority import check_priority, throttle_problem
from orchestrator.commands.cli import main as cli_main

linux_only = pytest.mark.skipif(not hasattr(os, "SCHED_FIFO"), reason="SCHED_FIFO is Linux's")


def _child(code: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=60,
    )


def _fifo_allowed() -> bool:
    """Whether this machine lets a process of ours take SCHED_FIFO (root or CAP_SYS_NICE)."""
    return (
        _child("import os; os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))").returncode
        == 0
    )


@linux_only
def test_a_priority_outside_the_fifo_range_is_refused_with_the_range():
    assert check_priority(1, "x") == 1 and check_priority(99, "x") == 99
    for bad in (0, 100, -5, "60", 60.0, True, None):
        with pytest.raises(
            ValueError, match=r"^rt = .*: a SCHED_FIFO priority is an integer in 1\.\.99$"
        ):
            check_priority(bad, "rt")


def test_rt_throttling_is_named_with_the_settings_and_the_way_out(tmp_path):
    runtime, period = tmp_path / "runtime", tmp_path / "period"
    period.write_text("1000000\n")
    runtime.write_text("950000\n")
    problem = throttle_problem(runtime_path=str(runtime), period_path=str(period))
    assert problem.startswith(
        "RT throttling is on (kernel.sched_rt_runtime_us = 950000 of kernel.sched_rt_period_us = "
        "1000000): a spinning servo loop at SCHED_FIFO would be stopped for 50 ms of every 1000 ms"
    )
    assert "sysctl kernel.sched_rt_runtime_us=-1" in problem
    runtime.write_text("-1\n")
    assert throttle_problem(runtime_path=str(runtime), period_path=str(period)) is None
    # a kernel without the setting
    assert throttle_problem(runtime_path=str(tmp_path / "none"), period_path=str(period)) is None


@linux_only
def test_a_refused_priority_says_what_would_allow_it():
    code = """
        import os, resource
        from hw_adapter.realtime_priority import RealtimePriorityError, set_fifo
        resource.setrlimit(resource.RLIMIT_RTPRIO, (0, 0))
        if os.geteuid() == 0:  # as nobody, who has no CAP_SYS_NICE (after the imports, which root can read)
            os.setgid(65534)
            os.setuid(65534)
        try:
            set_fifo(10)
        except RealtimePriorityError as exc:
            print(exc)
        else:
            print("granted")
    """
    run = _child(code)
    assert run.returncode == 0, run.stderr
    if run.stdout.strip() == "granted":
        pytest.skip("this process has CAP_SYS_NICE without being root")
    assert run.stdout.strip() == (
        "SCHED_FIFO priority 10 refused (Operation not permitted): it needs root, CAP_SYS_NICE or "
        "an RLIMIT_RTPRIO of at least 10 (this process has 0; 'rtprio' in /etc/security/limits.conf)"
    )


@linux_only
def test_fifo_is_taken_for_the_thread_not_passed_to_children_and_given_back():
    if not _fifo_allowed():
        pytest.skip("SCHED_FIFO is not allowed here (needs root or CAP_SYS_NICE)")
    code = """
        import os, subprocess, sys
        from hw_adapter.realtime_priority import current, restore, set_fifo
        before = set_fifo(10)
        child = subprocess.run([sys.executable, "-c", "import os; print(os.sched_getscheduler(0))"],
                               capture_output=True, text=True).stdout.strip()
        print(before.describe(), current().describe(), child == str(os.SCHED_OTHER))
        restore(before)
        print(current().describe())
    """
    run = _child(code)
    assert run.returncode == 0, run.stderr
    assert run.stdout.split("\n")[:2] == ["SCHED_OTHER SCHED_FIFO 10 True", "SCHED_OTHER"]


def test_pmac_sim_refuses_a_priority_out_of_range_in_lock_step_and_under_rt_throttling(
    monkeypatch, capsys, tmp_path
):
    if not hasattr(os, "SCHED_FIFO"):
        pytest.skip("SCHED_FIFO is Linux's")
    assert cli_main(["pmac-sim", "--port", "0", "--rt-priority", "0"]) == 2
    assert (
        "error: --rt-priority = 0: a SCHED_FIFO priority is an integer in 1..99"
        in capsys.readouterr().err
    )
    assert cli_main(["pmac-sim", "--port", "0", "--lockstep", "--rt-priority", "5"]) == 2
    assert (
        "error: --rt-priority 5: only in real-time mode (lock-step runs on no clock)"
        in capsys.readouterr().err
    )
    runtime = tmp_path / "runtime"
    runtime.write_text("950000\n")
    monkeypatch.setattr(realtime_priority, "RT_RUNTIME_PATH", str(runtime))
    # the spinning clock is the default
    assert cli_main(["pmac-sim", "--port", "0", "--rt-priority", "5"]) == 2
    assert (
        "error: --rt-priority 5 with --servo-clock spin: RT throttling is on"
        in capsys.readouterr().err
    )


def test_pmac_sim_whose_priority_is_refused_exits_before_its_banner_with_the_reason(
    monkeypatch, capsys
):
    if not hasattr(os, "SCHED_FIFO"):
        pytest.skip("SCHED_FIFO is Linux's")

    # as the kernel refuses a process without CAP_SYS_NICE (tested above, for real)
    def refused(priority):
        raise realtime_priority.RealtimePriorityError(
            f"SCHED_FIFO priority {priority} refused (Operation not permitted)"
        )

    monkeypatch.setattr(realtime_priority, "set_fifo", refused)
    assert (
        cli_main(
            [
                "pmac-sim",
                "--port",
                "0",
                "--lockstep-port",
                "0",
                "--servo-clock",
                "sleep",
                "--rt-priority",
                "5",
            ]
        )
        == 2
    )
    out = capsys.readouterr()
    # the adapter waits for the banner: none, so it reports the error
    assert "simulated Turbo PMAC on" not in out.out
    assert (
        "wdpr-cosim pmac-sim: error: SCHED_FIFO priority 5 refused (Operation not permitted)"
        in out.err
    )


def test_the_adapter_takes_a_priority_only_in_real_time_and_in_range():
    from hw_adapter.adapter import PmacAdapter

    with pytest.raises(
        ScenarioError, match=r"components\.plant\.rt_priority = 50: only in real-time mode"
    ):
        PmacAdapter("plant", {"mode": "lockstep", "rt_priority": 50})
    if hasattr(os, "SCHED_FIFO"):
        with pytest.raises(
            ScenarioError,
            match=r"components\.plant\.rt_priority = 100: a SCHED_FIFO priority is an integer in 1\.\.99",
        ):
            PmacAdapter("plant", {"mode": "realtime", "rt_priority": 100})
    assert PmacAdapter("plant", {"mode": "realtime", "rt_priority": 50}).rt_priority == 50


def test_the_adapter_refuses_a_spinning_tick_loop_at_fifo_under_rt_throttling_before_starting_anything(
    monkeypatch, tmp_path
):
    from component_api.errors import CosimError
    from hw_adapter.adapter import PmacAdapter

    if not hasattr(os, "SCHED_FIFO"):
        pytest.skip("SCHED_FIFO is Linux's")
    runtime = tmp_path / "runtime"
    runtime.write_text("950000\n")
    monkeypatch.setattr(realtime_priority, "RT_RUNTIME_PATH", str(runtime))
    adapter = PmacAdapter("plant", {"mode": "realtime", "rt_priority": 60, "tick_clock": "spin"})
    with pytest.raises(
        CosimError,
        match=r"plant: tick loop priority failed at t = 0\.000000 s: rt_priority = 60 with "
        r"tick_clock = 'spin': RT throttling is on .* a spinning tick loop at SCHED_FIFO "
        r"would be stopped for 50 ms of every 1000 ms; .* or use tick_clock = 'sleep-spin'",
    ):
        adapter.initialize(0.0)
    assert adapter._simulator is None
    adapter.terminate()
