"""End-to-end runs through real FMUs, read back with the mcap reader."""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from orchestrator.cosim.run import make_components, run_scenario
from orchestrator.cosim.scenario import load_scenario
from orchestrator.log.protobuf_schemas import message_class
from orchestrator.log.reader import read_run
from orchestrator.log.writer_process import ROWS_PER_BLOCK, LogProcess, encode_frame, serve
from orchestrator.report.write import export_csv, write_report
from tests.orchestrator.conftest import short_scenario
from wdpr.closed_loop import run_closed_loop
from wdpr.controller import make_gains
from wdpr.controller_options import PAPER_KD, PAPER_KP
from wdpr.equilibrium import set_initial_rate, static_equilibrium
from wdpr.geometry import load_geometry
from wdpr.model import build_model
from wdpr.params import load_physical_params
from wdpr.plant import Plant
from wdpr.trajectories import NOMINAL_POSE, prototype_1dof

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def prototype_run(built_fmus, tmp_path_factory):
    folder = tmp_path_factory.mktemp("proto")
    scenario = load_scenario(short_scenario(folder, "prototype-1dof", built_fmus, stop_time_s=0.3))
    result = run_scenario(scenario, folder / "run.mcap")
    return scenario, result


def test_gauss_seidel_cosimulation_reproduces_the_direct_core_loop(prototype_run):
    scenario, result = prototype_run
    run = read_run(result.mcap_path)
    params = load_physical_params()
    model = build_model(load_geometry("feasible"), params)
    eq = static_equilibrium(model, NOMINAL_POSE, True, 5.0, 500.0)
    y0 = eq.y0.copy()
    set_initial_rate(y0, model, True, np.array([0.2, 0, 0, 0, 0, 0]))
    plant = Plant(model, y0, eq.rest0_m, True, params.integration.rigid_substep_s)
    gains = make_gains(
        PAPER_KP,
        PAPER_KD,
        50.0,
        2e-3,
        2e-2,
        np.full(5, 0.05),
        20.0,
        0.0,
        0.64,
        "rbf_pd",
        "bounded",
        5.0,
        500.0,
    )
    log = run_closed_loop(
        plant, gains, model, prototype_1dof(), scenario.step_s, scenario.stop_time_s
    )
    X_cosim = run.topics["/plant/state"]["X"][:-1]  # states at the start of each step
    np.testing.assert_allclose(X_cosim, log.X, rtol=0, atol=1e-12)
    np.testing.assert_allclose(run.topics["/controller/output"]["tau"], log.tau, rtol=0, atol=1e-12)


def test_mcap_log_round_trips_with_schemas_metadata_and_the_scenario_attached(prototype_run):
    scenario, result = prototype_run
    with open(result.mcap_path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        topics = {c.topic: c for c in summary.channels.values()}
        assert {
            "/reference",
            "/plant/state",
            "/plant/tensions",
            "/plant/motors",
            "/controller/output",
            "/controller/rbf",
            "/foxglove/end_effector",
            "/foxglove/wires",
        } <= set(topics)
        schemas = {s.id: s for s in summary.schemas.values()}
        assert schemas[topics["/foxglove/end_effector"].schema_id].name == "foxglove.FrameTransform"
        state_schema = schemas[topics["/plant/state"].schema_id]
        assert (state_schema.name, state_schema.encoding) == ("wdpr.PlantState", "protobuf")
        assert topics["/plant/state"].message_encoding == "protobuf"
        state_class = message_class(state_schema.name, state_schema.data)
        assert [f.name for f in state_class.DESCRIPTOR.fields] == ["t", "X", "dX"]
        # protobuf's default (orchestrator.log.mcap_writer.DEFAULT_COMPRESSIONS)
        assert summary.chunk_indexes and summary.chunk_indexes[0].compression == "lz4"
        steps = int(round(scenario.stop_time_s / scenario.step_s))
        counts = summary.statistics.channel_message_counts
        # the initial state, then one per step
        assert counts[topics["/plant/state"].id] == steps + 1
        assert counts[topics["/reference"].id] == steps
        first = next(reader.iter_messages(topics=["/plant/state"]))
        assert first[2].log_time == 0
        assert state_class.FromString(first[2].data).X[2] == pytest.approx(-0.582)
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        assert meta["run"]["scenario"] == "prototype-1dof" and meta["versions"]["mcap"]
        attachment = next(reader.iter_attachments())
        assert attachment.data.decode() == scenario.text
    run = read_run(result.mcap_path)
    assert run.complete
    t = run.topics["/plant/state"]["t"]
    np.testing.assert_allclose(np.diff(t), scenario.step_s, atol=1e-12)


def test_a_zstd_log_holds_the_messages_of_the_default_lz4_log(prototype_run, tmp_path):
    scenario, result = prototype_run
    text = scenario.path.read_text().replace(
        'algorithm = "gauss-seidel"', 'algorithm = "gauss-seidel"\nlog_compression = "zstd"'
    )
    (tmp_path / "zstd.toml").write_text(text)
    zstd = run_scenario(load_scenario(tmp_path / "zstd.toml"), tmp_path / "zstd.mcap")

    def messages(path):
        with open(path, "rb") as f:
            reader = make_reader(f)
            compressions = {c.compression for c in reader.get_summary().chunk_indexes}
            return compressions, [
                (c.topic, m.log_time, m.data)
                for _, c, m in reader.iter_messages(log_time_order=False)
            ]

    (lz4_kind, lz4_messages), (zstd_kind, zstd_messages) = (
        messages(result.mcap_path),
        messages(zstd.mcap_path),
    )
    assert lz4_kind == {"lz4"} and zstd_kind == {"zstd"}
    assert zstd_messages == lz4_messages and len(zstd_messages) > 1000


def test_a_json_log_takes_zstd_by_default_and_the_compression_it_is_given(tmp_path):
    """The default compression follows the encoding (JSON's text: zstd), also for a scenario
    whose encoding is replaced, and an explicit one wins."""
    path = Path(__file__).parents[2] / "scenarios" / "prototype-1dof.toml"
    base = path.read_text()
    for extra, expected in (
        ('log_encoding = "json"', "zstd"),
        ('log_encoding = "json"\nlog_compression = "lz4"', "lz4"),
        ("", "lz4"),
    ):
        text = base.replace('algorithm = "gauss-seidel"', f'algorithm = "gauss-seidel"\n{extra}')
        (tmp_path / "s.toml").write_text(text)
        assert load_scenario(tmp_path / "s.toml").chunk_compression == expected, extra
    default = load_scenario(tmp_path / "s.toml")
    assert dataclasses.replace(default, log_encoding="json").chunk_compression == "zstd"


def test_report_and_csv_come_from_the_log_alone(prototype_run, tmp_path):
    _, result = prototype_run
    metrics, figures = write_report(result.mcap_path, tmp_path / "report")
    assert (tmp_path / "report" / "metrics.json").exists()
    assert json.loads((tmp_path / "report" / "metrics.json").read_text())["axes"]["x"][
        "amplitude"
    ] == pytest.approx(0.2, abs=1e-3)
    # a prototype run: the figures of the paper's section 6
    assert {
        "fig17_actual_pose.png",
        "fig20_motor1_speed.png",
        "fig23_motor1_torque.png",
    } <= {p.name for p in figures}
    assert all(p.stat().st_size > 5000 for p in figures)
    assert metrics["torque"]["peak_N_m"] <= metrics["torque"]["limit_N_m"] + 1e-12
    csvs, complete, _ = export_csv(result.mcap_path, tmp_path / "csv")
    assert complete
    state = np.loadtxt(
        next(p for p in csvs if p.name == "plant_state.csv"), delimiter=",", skiprows=1
    )
    np.testing.assert_allclose(
        state[:, 1:7], read_run(result.mcap_path).topics["/plant/state"]["X"]
    )


def test_jacobi_master_runs_the_same_scenario_one_step_behind(built_fmus, tmp_path):
    gs = load_scenario(short_scenario(tmp_path, "prototype-1dof", built_fmus, stop_time_s=0.05))
    jac = load_scenario(
        short_scenario(
            tmp_path,
            "prototype-1dof",
            built_fmus,
            stop_time_s=0.05,
            **{'algorithm = "gauss-seidel"': 'algorithm = "jacobi"'},
        )
    )
    a = read_run(run_scenario(gs, tmp_path / "gs.mcap").mcap_path).topics["/plant/state"]["X"]
    b = read_run(run_scenario(jac, tmp_path / "jac.mcap").mcap_path).topics["/plant/state"]["X"]
    assert np.max(np.abs(a - b)) > 0  # the plant sees each torque one step later
    assert np.max(np.abs(a - b)) < 1e-3  # but follows the same path


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_the_compiled_fmu_step_and_the_ctypes_calls_run_the_same_scenario_bit_for_bit(
    built_fmus, tmp_path, monkeypatch, algorithm
):
    from orchestrator.cosim import fmu_step

    scenario = load_scenario(
        short_scenario(
            tmp_path,
            "paper-6dof-honest",
            built_fmus,
            stop_time_s=0.05,
            **{'algorithm = "gauss-seidel"': f'algorithm = "{algorithm}"'},
        )
    )
    assert fmu_step.load() is not None, "no C compiler: the compiled step is not tested"
    compiled = read_run(run_scenario(scenario, tmp_path / "compiled.mcap").mcap_path).topics
    # every FMU call through ctypes, the copies in Python
    monkeypatch.setattr(fmu_step, "load", lambda: None)
    plain = read_run(run_scenario(scenario, tmp_path / "plain.mcap").mcap_path).topics
    for topic, fields in (
        ("/plant/state", ("X", "dX")),
        ("/controller/output", ("tau", "saturated")),
        ("/plant/tensions", ("n_slack",)),
    ):
        for field in fields:
            assert np.array_equal(compiled[topic][field], plain[topic][field]), (topic, field)
    assert len(compiled["/plant/state"]["t"]) == 101


def _start_long_run(built_fmus, tmp_path, **popen):
    scenario = short_scenario(tmp_path, "prototype-1dof", built_fmus, stop_time_s=60.0)
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "orchestrator.commands.cli",
            "run",
            str(scenario),
            "--out",
            str(tmp_path / "out"),
            "--quiet",
        ],
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        **popen,
    )
    log = tmp_path / "out" / "run.mcap"
    deadline = time.time() + 120
    while time.time() < deadline and (not log.exists() or log.stat().st_size < 600_000):
        time.sleep(0.2)
    return proc, log


@pytest.mark.slow
def test_ctrl_c_stops_the_run_and_still_closes_the_log(built_fmus, tmp_path):
    proc, log = _start_long_run(built_fmus, tmp_path)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, out + err
    assert "interrupted by SIGINT: the log was closed properly" in out
    run = read_run(log)
    assert run.complete and len(run.topics["/plant/state"]["t"]) > 100
    with open(log, "rb") as f:
        assert make_reader(f).get_summary() is not None  # footer and summary written
    assert (tmp_path / "out" / "metrics.json").exists()


@pytest.mark.slow
def test_a_killed_master_leaves_a_closed_log_marked_aborted(built_fmus, tmp_path):
    proc, log = _start_long_run(built_fmus, tmp_path)
    os.kill(proc.pid, signal.SIGKILL)  # the log writer process lives on and closes the file
    proc.communicate(timeout=60)
    deadline = time.time() + 60
    while not (run := read_run(log)).complete and time.time() < deadline:
        time.sleep(0.2)
    assert run.complete and run.metadata["outcome"]["status"] == "aborted"
    t = run.topics["/plant/state"]["t"]
    assert len(t) > 100 and np.all(np.diff(t) > 0)


def test_a_frame_cut_short_by_a_killed_master_still_ends_the_log_as_aborted(built_fmus, tmp_path):
    """The master can die inside a frame; the writer keeps the blocks before it and closes the file."""
    scenario = load_scenario(
        short_scenario(tmp_path, "prototype-1dof", built_fmus, stop_time_s=1.0)
    )
    log = LogProcess(
        tmp_path / "cut.mcap", {}, {}, make_components(scenario, None, None), scenario.step_s, 1
    )
    rows = np.zeros((2 * ROWS_PER_BLOCK, log.width))
    rows[:, 0] = np.arange(2 * ROWS_PER_BLOCK)
    rows[:, 1] = rows[:, 0] * scenario.step_s
    blocks = [
        encode_frame(("rows", rows[i : i + ROWS_PER_BLOCK].tobytes())) for i in (0, ROWS_PER_BLOCK)
    ]
    stream = io.BytesIO(encode_frame(log.opening) + blocks[0] + blocks[1][: len(blocks[1]) // 2])
    with contextlib.redirect_stdout(io.StringIO()):  # the writer's "ready" line
        serve(stream)
    run = read_run(tmp_path / "cut.mcap")
    assert run.complete and run.metadata["outcome"]["status"] == "aborted"
    assert len(run.topics["/plant/state"]["t"]) == ROWS_PER_BLOCK


@pytest.mark.slow
def test_sigterm_to_the_whole_group_stops_the_run_like_ctrl_c_and_exits_143(built_fmus, tmp_path):
    proc, log = _start_long_run(built_fmus, tmp_path, start_new_session=True)
    os.killpg(proc.pid, signal.SIGTERM)  # as systemd or a CI runner sends it: master and log writer
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 143, out + err
    assert "interrupted by SIGTERM: the log was closed properly" in out and "Traceback" not in err
    run = read_run(log)
    assert run.complete and run.metadata["outcome"]["status"] == "interrupted"
    assert "SIGTERM" in run.metadata["outcome"]["detail"]
    metrics = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert metrics["duration_s"] > 0.05 and metrics["claims"]["verdicts"]


@pytest.mark.slow
def test_killing_every_process_of_a_run_leaves_a_log_that_recover_makes_complete(
    built_fmus, tmp_path
):
    proc, log = _start_long_run(built_fmus, tmp_path, start_new_session=True)
    os.killpg(proc.pid, signal.SIGKILL)  # master and log writer at once
    proc.communicate(timeout=60)
    run = read_run(log)
    assert not run.complete
    t = run.topics["/plant/state"]["t"]
    assert len(t) > 100 and np.all(np.diff(t) > 0)
    # what the stream reader gets back of the cut file, message by message
    with open(log, "rb") as f:
        from mcap.records import Message
        from mcap.stream_reader import StreamReader

        cut_messages = []
        try:
            for record in StreamReader(f).records:
                if isinstance(record, Message):
                    cut_messages.append((record.channel_id, record.log_time, record.data))
        except Exception:
            pass
    cli = [sys.executable, "-m", "orchestrator.commands.cli"]
    report = subprocess.run(
        [*cli, "report", str(log), "--out", str(tmp_path / "cut-report")],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert report.returncode == 0 and f"note: {log} was cut short (not closed)" in report.stdout, (
        report.stderr
    )
    assert f"t = 0 .. {t[-1]:.4f} s" in report.stdout
    fixed = subprocess.run(
        [*cli, "recover", str(log)], cwd=REPO, capture_output=True, text=True, timeout=300
    )
    assert fixed.returncode == 0 and f"recovered {len(cut_messages)} messages" in fixed.stdout, (
        fixed.stdout + fixed.stderr
    )
    assert log.with_name("run.mcap.cut").exists()
    with open(log, "rb") as f:
        reader = make_reader(f)  # the summary and indexes are there: the seeking reader opens it
        assert reader.get_summary() is not None
        recovered = [(c.topic, m.log_time, m.data) for _, c, m in reader.iter_messages()]
    assert len(recovered) == len(cut_messages)
    assert sorted(r[1:] for r in recovered) == sorted(c[1:] for c in cut_messages)
    again = read_run(log)
    assert again.complete and again.metadata["outcome"]["status"] == "aborted"
    np.testing.assert_array_equal(again.topics["/plant/state"]["t"], t)
    second = subprocess.run(
        [*cli, "recover", str(log)], cwd=REPO, capture_output=True, text=True, timeout=300
    )
    assert second.returncode == 0 and "is complete" in second.stdout


def test_a_diverging_run_exits_3_and_still_writes_its_log_and_report(built_fmus, tmp_path):
    scenario = short_scenario(tmp_path, "paper-6dof-literal", built_fmus, stop_time_s=0.2)
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "orchestrator.commands.cli",
            "run",
            str(scenario),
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
    # non-finite torques
    assert "STOPPED: controller: fmi2DoStep failed at t = 0.073500 s" in result.stdout
    tensions = next(
        line for line in result.stdout.splitlines() if line.strip().startswith("tensions")
    )
    # the diverged tensions in 4 digits, not 260
    assert len(tensions) < 120 and "e+" in tensions, tensions
    metrics = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert metrics["outcome"]["status"] == "failed" and metrics["stopped_early"]
    assert read_run(tmp_path / "out" / "run.mcap").complete  # closed properly despite the failure


def test_ablation_runs_every_variant_and_prints_one_table(built_fmus, tmp_path):
    scenario = short_scenario(tmp_path, "ablation", built_fmus, stop_time_s=0.05)
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "orchestrator.commands.cli",
            "run",
            str(scenario),
            "--out",
            str(tmp_path / "out"),
            "--quiet",
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    table = result.stdout.split("variant")[-1]
    assert all(v in table for v in ("pd", "rbf_pd", "computed_torque"))
    assert all(
        (tmp_path / "out" / v / "metrics.json").exists()
        for v in ("pd", "rbf_pd", "computed_torque")
    )


def _as_a_foreground_job() -> None:
    """In the child before it runs the command: SIGINT as a terminal's foreground job has it.
    A test process started as a background job of a shell (``pytest ... &``) ignores SIGINT,
    and its children inherit that (POSIX): Python then installs no Ctrl-C handler, and the
    command, rightly, runs on."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _wait_for_its_python(pid: int, timeout_s: float = 30.0) -> None:
    """Until the command's Python runs its own code: the first thing it does is start a log
    writer process. (A Ctrl-C before the interpreter has its handler ends any program, by the
    signal: exit -2, not this test's subject.)"""
    children = Path(f"/proc/{pid}/task/{pid}/children")
    deadline = time.monotonic() + timeout_s
    while children.exists() and not children.read_text().split():
        if time.monotonic() > deadline:
            raise AssertionError(f"the command (pid {pid}) started no log writer in {timeout_s} s")
        time.sleep(0.01)


# 0.3 s after its Python started: while the modules load; 1.5 s (in FMU start-up) once ended -2
# on a fresh machine: see the note
@pytest.mark.parametrize("after_s", [0.3])
def test_ctrl_c_during_start_up_exits_130_without_a_traceback(built_fmus, tmp_path, after_s):
    scenario = short_scenario(tmp_path, "prototype-1dof", built_fmus, stop_time_s=60.0)
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "orchestrator.commands.cli",
            "run",
            str(scenario),
            "--out",
            str(tmp_path / "out"),
            "--quiet",
        ],
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=_as_a_foreground_job,
    )
    _wait_for_its_python(proc.pid)
    time.sleep(after_s)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, f"exit {proc.returncode}: {out}{err}"
    assert "Traceback" not in err and "Traceback" not in out


@pytest.mark.parametrize(
    "replace, named",
    [
        (
            {'wire_model = "rigid"': 'wire_model = "rigid", mass_kg = -2.0'},
            "components.plant.parameters.mass_kg = -2.0 is outside the allowed range [0.001, 1000.0] kg",
        ),
        (
            {'wire_model = "rigid"': 'wire_model = "rigid", gravity_m_per_s2 = "strong"'},
            "components.plant.parameters.gravity_m_per_s2 = 'strong' must be a number",
        ),
    ],
)
def test_a_bad_fmu_parameter_is_one_line_and_exit_2_before_any_output(
    built_fmus, tmp_path, replace, named
):
    scenario = short_scenario(tmp_path, "prototype-1dof", built_fmus, **replace)
    out = tmp_path / "out"
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "orchestrator.commands.cli",
            "run",
            str(scenario),
            "--out",
            str(out),
            "--quiet",
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 2, result.stdout + result.stderr
    assert result.stderr.strip().splitlines() == [f"wdpr-cosim run: error: {named}"]
    assert "running" not in result.stdout and not out.exists()


def test_an_fmu_that_refuses_its_parameters_at_initialisation_names_them_and_the_log_keeps_the_outcome(
    built_fmus, tmp_path
):
    """What only the FMU can check, it checks when it initialises (a geometry file of 7 wires
    loads, but the plant's outputs are for 8): the message is whole on one line, and the log
    keeps the run's outcome. (A geometry that does not load at all is refused before the run:
    tests/orchestrator/test_cli_bad_inputs.py.)"""
    from wdpr.geometry import GEOMETRY_DIR

    head, *wires = (GEOMETRY_DIR / "feasible.toml").read_text().split("\n[[wire]]\n")
    seven = tmp_path / "seven.toml"
    seven.write_text("\n[[wire]]\n".join([head, *wires[:7]]))
    scenario = short_scenario(
        tmp_path,
        "prototype-1dof",
        built_fmus,
        **{
            'parameters = { geometry = "feasible", wire_model': (
                f'parameters = {{ geometry = "{seven}", wire_model'
            )
        },
    )
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "orchestrator.commands.cli",
            "run",
            str(scenario),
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
    stopped = next(line for line in result.stdout.splitlines() if "STOPPED" in line)
    assert "has 7 wires; this FMU's wire outputs (theta, T, L, ...) are 8" in stopped
    run = read_run(tmp_path / "out" / "run.mcap")
    assert run.complete and run.metadata["outcome"]["status"] == "failed"
    assert "has 7 wires" in run.metadata["outcome"]["detail"]


def test_a_run_with_no_figures_writes_its_log_and_metrics_and_no_png(built_fmus, tmp_path):
    from orchestrator.commands.cli import main
    from tests.orchestrator.conftest import short_scenario

    path = short_scenario(tmp_path, "paper-6dof", built_fmus, stop_time_s=0.05)
    out = tmp_path / "out"
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        assert main(["run", str(path), "--out", str(out), "--quiet", "--no-figures"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["metrics.json", "run.mcap"]
    assert json.loads((out / "metrics.json").read_text())["claims"]["verdicts"]
    assert "metrics.json and no figures (--no-figures)" in printed.getvalue()


def test_the_report_preload_runs_below_the_masters_priority_and_leaves_the_master_as_it_was(
    tmp_path,
):
    (tmp_path / "nice_probe.py").write_text(
        "import os, threading\nseen = os.getpriority(os.PRIO_PROCESS, threading.get_native_id())\n"
    )
    probe = (
        "import os, sys, threading\n"
        f"sys.path.insert(0, {str(tmp_path)!r})\n"
        "def nice():\n"
        "    return os.getpriority(os.PRIO_PROCESS, threading.get_native_id())\n"
        "from orchestrator.commands.run import PRELOAD_NICE, ReportPreload\n"
        "before = nice()\n"
        "preload = ReportPreload(figures=True)\n"
        "preload.modules = ['nice_probe']\n"
        "preload.start()\n"
        "preload.join()\n"
        "import nice_probe\n"
        "print(before, nice(), nice_probe.seen, PRELOAD_NICE)\n"
    )
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    before, after, seen, increment = done.stdout.split(" ", 3)
    assert int(before) == int(after)
    assert int(seen) == min(19, int(before) + int(increment))


def test_the_report_preload_loads_matplotlib_without_set_docstrings_and_only_for_figures():
    """The run command's preload imports the figures with matplotlib's generated ``set``
    docstrings skipped (as the report's figure processes do, whose PNGs are tested
    byte-identical); without figures it loads no matplotlib at all."""
    probe = (
        "import sys\n"
        "from orchestrator.commands.run import ReportPreload\n"
        "figures = sys.argv[1] == 'figures'\n"
        "preload = ReportPreload(figures=figures)\n"
        "preload.start()\n"
        "preload.join()\n"
        "if figures:\n"
        "    from matplotlib.lines import Line2D\n"
        "    print('set docstring', Line2D.set.__doc__)\n"
        "print('matplotlib loaded', 'matplotlib' in sys.modules)\n"
    )
    for kind, expected in (
        ("figures", ["set docstring None", "matplotlib loaded True"]),
        ("none", ["matplotlib loaded False"]),
    ):
        done = subprocess.run([sys.executable, "-c", probe, kind], capture_output=True, text=True)
        assert done.returncode == 0, done.stderr
        assert done.stdout.splitlines() == expected


def test_the_console_script_ends_a_run_without_teardown_and_with_everything_written(
    built_fmus, tmp_path
):
    """`entry` (the console script) skips the interpreter's teardown after a run: the process
    ends with main's status, its last line printed, metrics.json whole and the log complete;
    an exit handler still runs, a destructor that only the teardown would call does not."""
    from tests.orchestrator.conftest import short_scenario

    path = short_scenario(tmp_path, "paper-6dof", built_fmus, stop_time_s=0.05)
    out = tmp_path / "out"
    probe = (
        "import atexit, sys\n"
        "class Teardown:\n"
        "    def __del__(self):\n"
        "        print('teardown ran', flush=True)\n"
        "keep = Teardown()\n"
        "atexit.register(lambda: print('exit handler ran', flush=True))\n"
        "from orchestrator.commands.cli import entry\n"
        f"entry(['run', {str(path)!r}, '--out', {str(out)!r}, '--quiet', '--no-figures'])\n"
    )
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert "no figures (--no-figures)" in lines[-2] and lines[-1] == "exit handler ran"
    assert "teardown ran" not in done.stdout
    assert json.loads((out / "metrics.json").read_text())["claims"]["verdicts"]
    with open(out / "run.mcap", "rb") as f:
        assert make_reader(f).get_summary().statistics.message_count > 100
    bad = subprocess.run(
        [sys.executable, "-c", probe.replace(str(path), str(tmp_path / "missing.toml"))],
        capture_output=True,
        text=True,
    )
    assert bad.returncode == 2 and "missing.toml" in bad.stderr and "teardown ran" not in bad.stdout


def test_the_progress_bar_is_drawn_on_a_terminal_and_left_out_of_a_pipe(built_fmus, tmp_path):
    """The bar redraws its line with carriage returns: on a terminal (a pseudo-terminal here)
    it is drawn; into a pipe or a file (a CI log) it would be one line of every redraw, so
    nothing of it is written."""
    import pty

    from tests.orchestrator.conftest import short_scenario

    path = short_scenario(tmp_path, "paper-6dof", built_fmus, stop_time_s=0.05)
    command = [sys.executable, "-m", "orchestrator.commands.cli", "run", str(path), "--no-figures"]
    piped = subprocess.run(
        [*command, "--out", str(tmp_path / "piped")], capture_output=True, text=True, cwd=REPO
    )
    assert piped.returncode == 0, piped.stderr
    assert "\r" not in piped.stderr and "%" not in piped.stderr
    terminal, child_side = pty.openpty()
    drawn = bytearray()
    try:
        child = subprocess.Popen(
            [*command, "--out", str(tmp_path / "terminal")],
            stdout=subprocess.DEVNULL,
            stderr=child_side,
            cwd=REPO,
        )
        os.close(child_side)
        with contextlib.suppress(OSError):  # EIO once the child, the terminal's writer, is gone
            while chunk := os.read(terminal, 65536):  # read as it comes: a full terminal blocks
                drawn += chunk
        assert child.wait(timeout=60) == 0
    finally:
        os.close(terminal)
    assert b"\r  [" in drawn and b"100.0 %" in drawn
