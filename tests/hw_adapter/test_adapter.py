"""The adapter in a real co-simulation: controller FMU -> PMAC protocol over TCP -> servo core."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from component_api.errors import CosimError
from hw_adapter.adapter import PmacAdapter
from orchestrator.cosim.run import run_scenario
from orchestrator.cosim.scenario import load_scenario
from orchestrator.log.reader import read_run
from tests.orchestrator.conftest import short_scenario


def _run(
    built_fmus, tmp_path: Path, name: str, variant: str | None = None, stop_time_s: float = 0.1
):
    scenario = load_scenario(
        short_scenario(tmp_path, "prototype-1dof-pmac", built_fmus, stop_time_s=stop_time_s)
    )
    return read_run(run_scenario(scenario, tmp_path / f"{name}.mcap", variant).mcap_path)


def test_lockstep_adapter_run_is_reproduced_bit_for_bit_and_tracks(built_fmus, tmp_path):
    a, b = _run(built_fmus, tmp_path, "a"), _run(built_fmus, tmp_path, "b")
    for topic in ("/plant/state", "/plant/motors", "/controller/output"):
        for field, values in a.topics[topic].items():
            assert np.array_equal(values, b.topics[topic][field]), (topic, field)
    X, Xd = a.topics["/plant/state"]["X"][:-1], a.topics["/reference"]["Xd"]
    assert len(X) == 113  # 0.1 s at 2 servo cycles per tick
    assert np.max(np.abs(X - Xd)[:, 0]) < 2e-3  # follows the 1-DOF path within 2 mm from the start
    assert np.max(np.abs(a.topics["/controller/output"]["tau"])) <= 0.64 + 1e-12
    # the 3D view works for hardware runs too (geometry from the adapter)
    with open(tmp_path / "a.mcap", "rb") as f:
        wires = list(make_reader(f).iter_messages(topics=["/foxglove/wires"]))
    assert len(wires) >= 5


def test_a_command_delay_in_lockstep_acts_one_servo_cycle_late_and_stays_reproducible(
    built_fmus, tmp_path
):
    plain = _run(built_fmus, tmp_path, "plain", "lockstep", 0.03)
    late, again = (
        _run(built_fmus, tmp_path, n, "lockstep-latency", 0.03) for n in ("late", "again")
    )
    assert np.array_equal(
        late.topics["/plant/motors"]["theta"], again.topics["/plant/motors"]["theta"]
    )
    assert not np.array_equal(
        late.topics["/plant/motors"]["theta"], plain.topics["/plant/motors"]["theta"]
    )
    assert (
        plain.topics["/plant/motors"]["theta"][0].tolist()
        == late.topics["/plant/motors"]["theta"][0].tolist()
    )
    assert late.metadata["component.plant"]["mode"] == "lockstep"


def test_delay_tolerant_gains_keep_the_delayed_loop_out_of_saturation_where_the_papers_do_not(
    built_fmus, tmp_path
):
    def saturated_share_after_start(variant: str) -> float:
        out = _run(built_fmus, tmp_path, variant, variant, 0.3).topics["/controller/output"]
        return float(np.mean(np.asarray(out["saturated"], dtype=float)[np.asarray(out["t"]) > 0.1]))

    # eq. (33)'s gains with one servo cycle of delay
    assert saturated_share_after_start("lockstep-latency") > 0.5
    assert saturated_share_after_start("lockstep-latency-tolerant") < 0.01


def test_the_reply_limit_is_tight_in_real_time_loose_in_lock_step_and_must_be_positive():
    from component_api.errors import ScenarioError

    assert PmacAdapter("plant", {"mode": "realtime"}).max_reply_s == 0.05
    # a busy host is not a hung controller
    assert PmacAdapter("plant", {"mode": "lockstep"}).max_reply_s == 0.5
    assert PmacAdapter("plant", {"mode": "lockstep", "max_reply_s": 0.02}).max_reply_s == 0.02
    for bad in (0.0, -1.0, float("nan"), "fast", [0.1], True):
        with pytest.raises(
            ScenarioError,
            match=r"components\.plant\.max_reply_s = .* must be a finite number of seconds > 0",
        ):
            PmacAdapter("plant", {"max_reply_s": bad})


def test_the_encoder_check_allows_for_the_servo_cycles_that_really_passed():
    from component_api.errors import CosimError
    from hw_adapter.adapter import COUNT_RAD, MAX_MOTOR_SPEED_RAD_PER_S, PmacAdapter

    adapter = PmacAdapter("plant", {"mode": "realtime"})
    adapter.servo_period_s, adapter._started, adapter._last_counts = 0.4427e-3, False, None
    ok = ["800000" + "000000"] * 8  # amplifier enabled, no fault bits
    # counts a motor at 6000 rpm turns
    per_cycle = MAX_MOTOR_SPEED_RAD_PER_S * adapter.servo_period_s / COUNT_RAD
    adapter._check_status(ok, np.zeros(8), 1000)
    # 9 cycles' worth at full speed: a tick that came 7 cycles late
    late = np.full(8, 9 * per_cycle)
    adapter._check_status(ok, late, 1010)  # 10 cycles passed: plausible
    with pytest.raises(CosimError, match=r"motor 1: encoder jumped \d+ counts in 2 servo cycles"):
        adapter._check_status(ok, late + 9 * per_cycle, 1012)
    # the 24-bit counter wraps
    adapter._last_counts, adapter._last_servo_counter = (np.zeros(8), 2**24 - 1)
    adapter._check_status(ok, np.full(8, 5 * per_cycle), 9)


def test_an_unknown_servo_clock_is_refused_with_the_choices():
    from component_api.errors import ScenarioError

    with pytest.raises(
        ScenarioError,
        match=r"components.plant.servo_clock = 'fast' is not one of \('auto', 'spin', 'sleep'\)",
    ):
        PmacAdapter("plant", {"mode": "realtime", "servo_clock": "fast"})


def test_an_unknown_tick_clock_is_refused_with_the_choices_and_any_tick_clock_in_lock_step():
    from component_api.errors import ScenarioError

    assert PmacAdapter("plant", {"mode": "realtime", "tick_clock": "spin"}).tick_clock == "spin"
    with pytest.raises(
        ScenarioError,
        match=r"components.plant.tick_clock = 'busy' is not one of \('sleep-spin', 'spin'\)",
    ):
        PmacAdapter("plant", {"mode": "realtime", "tick_clock": "busy"})
    with pytest.raises(
        ScenarioError, match=r"components.plant.tick_clock = 'spin': only in real-time mode"
    ):
        PmacAdapter("plant", {"mode": "lockstep", "tick_clock": "spin"})


def test_a_command_delay_is_refused_in_real_time(built_fmus, tmp_path):
    from component_api.errors import ScenarioError

    with pytest.raises(
        ScenarioError, match="command_delay_cycles = 1: allowed 0 or more, and only in lock-step"
    ):
        PmacAdapter("plant", {"mode": "realtime", "command_delay_cycles": 1})


def test_a_command_delay_longer_than_the_tick_stops_the_run_with_the_allowed_range(
    built_fmus, tmp_path
):
    from component_api.errors import CosimError

    scenario = load_scenario(
        short_scenario(
            tmp_path,
            "prototype-1dof-pmac",
            built_fmus,
            stop_time_s=0.01,
            **{'geometry = "feasible"\n': 'geometry = "feasible"\ncommand_delay_cycles = 3\n'},
        )
    )
    with pytest.raises(
        CosimError,
        match=r"command_delay_cycles = 3 is longer than the tick \(2 servo cycles\); allowed 0..2",
    ):
        run_scenario(scenario, tmp_path / "late.mcap", "lockstep")


def test_a_real_time_run_reports_its_ticks_and_overruns_and_gives_the_cores_back(
    built_fmus, tmp_path
):
    from component_api.errors import CosimError

    scenario = load_scenario(
        short_scenario(tmp_path, "prototype-1dof-pmac", built_fmus, stop_time_s=0.05)
    )
    cores = os.sched_getaffinity(0)
    try:
        run_scenario(scenario, tmp_path / "rt.mcap", "realtime")
    # a slow or stalling machine may lose the loop; the log must still say how it went
    except CosimError as exc:
        assert str(exc).startswith("plant: "), exc
    report = read_run(tmp_path / "rt.mcap").metadata["component.plant"]
    assert report["mode"] == "realtime" and int(report["ticks"]) > 10
    assert (
        0 <= int(report["overruns"]) <= int(report["ticks"]) and float(report["worst_late_s"]) >= 0
    )
    assert os.sched_getaffinity(0) == cores  # the simulator had a core of its own only while it ran


def test_a_real_time_run_at_fifo_priority_says_so_and_gives_the_master_its_scheduling_back(
    built_fmus, tmp_path
):
    from hw_adapter.realtime_priority import current
    from tests.hw_adapter.test_realtime_priority import _fifo_allowed

    if not _fifo_allowed():
        pytest.skip("SCHED_FIFO is not allowed here (needs root or CAP_SYS_NICE)")
    scenario = load_scenario(
        short_scenario(tmp_path, "prototype-1dof-pmac", built_fmus, stop_time_s=0.05)
    )
    before = current()
    try:  # the sleeping servo clock: a spinning one at SCHED_FIFO needs RT throttling off, the machine's choice
        run_scenario(scenario, tmp_path / "fifo.mcap", "realtime-fifo-sleeping-clock")
    # a stalling machine may lose the loop; the log must still say how it went
    except CosimError as exc:
        assert str(exc).startswith("plant: "), exc
    report = read_run(tmp_path / "fifo.mcap").metadata["component.plant"]
    assert (
        report["scheduling"] == "SCHED_FIFO 60 (simulator), 59 (tick loop)"
        and int(report["ticks"]) > 10
    )
    assert current().describe() == before.describe()


def test_a_completed_run_reports_its_motors_killed_and_read_back(built_fmus, tmp_path):
    run = _run(built_fmus, tmp_path, "done", "lockstep", 0.02)
    assert run.metadata["outcome"]["status"] == "completed"
    assert (
        run.metadata["component.plant"]["motors"]
        == "killed: all 8 amplifiers off after Ctrl-K (status words read back)"
    )


def test_motors_that_cannot_be_reached_to_kill_are_reported_not_confirmed():
    adapter = PmacAdapter("plant", {"mode": "lockstep"})
    adapter.initialize(0.0)
    adapter._simulator.process.kill()  # the controller is gone: nobody can confirm the motors stopped
    adapter._simulator.process.wait(10)
    adapter.terminate()
    assert adapter.run_report()["motors"].startswith("NOT CONFIRMED killed: "), adapter.run_report()


def test_a_simulator_that_does_not_start_is_reported_with_its_exit_status_and_last_words(
    monkeypatch, tmp_path
):
    import hw_adapter.simulator_process as simulator_module

    fake = tmp_path / "python"
    fake.write_text(
        "#!/bin/sh\necho 'starting' >&2\necho 'cannot bind 127.0.0.1: address in use' >&2\nexit 7\n"
    )
    fake.chmod(0o755)
    monkeypatch.setattr(simulator_module.sys, "executable", str(fake))
    adapter = PmacAdapter("plant", {"mode": "lockstep"})
    with pytest.raises(
        CosimError,
        match=r"pmac-sim start failed .*no banner; exit status 7; its last words: starting \| "
        r"cannot bind 127\.0\.0\.1: address in use",
    ):
        adapter.initialize(0.0)
    adapter.terminate()  # closes what the failed start opened
    assert adapter.motors_report.startswith("never connected")


def test_a_real_time_run_whose_simulator_does_not_start_still_reports_its_timing(
    built_fmus, monkeypatch, tmp_path
):
    import hw_adapter.adapter as adapter_module
    from hw_adapter.simulator_process import SimulatorStartError

    # as pmac-sim ends when it refuses its options (the log writer needs the real python)
    def refused(*args, **kwargs):
        raise SimulatorStartError("no banner; exit status 2; its last words: refused")

    monkeypatch.setattr(adapter_module, "start_simulator", refused)
    scenario = load_scenario(
        short_scenario(tmp_path, "prototype-1dof-pmac", built_fmus, stop_time_s=0.05)
    )
    with pytest.raises(CosimError, match=r"pmac-sim start failed .*its last words: refused"):
        run_scenario(scenario, tmp_path / "none.mcap", "realtime")
    report = read_run(tmp_path / "none.mcap").metadata["component.plant"]
    assert report["ticks"] == "0" and report["motors"].startswith("never connected"), report
