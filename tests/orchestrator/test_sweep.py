"""`wdpr-cosim sweep` with real parts: a dask.distributed LocalCluster, a `dask scheduler` and two
`dask worker` processes on 127.0.0.1 (one of them killed mid-sweep), Parquet read back with
pandas and polars."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import polars as pl
import pytest

from orchestrator.sweep.runner import run_sweep
from orchestrator.sweep.spec import SweepError, load_sweep
from tests.orchestrator.conftest import short_scenario

REPO = Path(__file__).resolve().parents[2]
DASK = Path(sys.executable).with_name("dask")


def write_sweep(tmp_path: Path, base: Path, body: str, name: str = "t") -> Path:
    path = tmp_path / f"{name}.toml"
    path.write_text(f'name = "{name}"\nscenario = "{base}"\n{body}')
    return path


SIX_CASES = """
[cases]
"literal (diverges at 73.5 ms)" = {}

[cases."disturbance at 0.1, gamma 10"]
"components.disturbance.scale" = 0.1
"components.controller.parameters.gamma" = 10.0

[cases."disturbance at 0.1, gamma 20"]
"components.disturbance.scale" = 0.1
"components.controller.parameters.gamma" = 20.0

[cases."disturbance at 0.1, gamma 30"]
"components.disturbance.scale" = 0.1
"components.controller.parameters.gamma" = 30.0

[cases."disturbance at 0.1, gamma 40"]
"components.disturbance.scale" = 0.1
"components.controller.parameters.gamma" = 40.0

[cases."refused by the FMU"]
"components.disturbance.scale" = 0.1
"components.controller.parameters.tension_min_N" = 600.0
"""


@pytest.fixture
def literal(built_fmus, tmp_path):
    return short_scenario(tmp_path, "paper-6dof-literal", built_fmus, stop_time_s=0.2)


def test_a_local_cluster_runs_every_run_once_with_divergence_and_refusal_as_rows(literal, tmp_path):
    sweep = load_sweep(write_sweep(tmp_path, literal, SIX_CASES))
    result = run_sweep(sweep, tmp_path / "out", workers=2, progress=False)
    assert result.ran == 6 and result.failed == 2
    frame = pd.read_parquet(tmp_path / "out" / "results.parquet")
    assert sorted(frame["run_id"]) == [f"c{i:03d}" for i in range(6)]
    by_case = frame.set_index("case")
    diverged = by_case.loc["literal (diverges at 73.5 ms)"]
    assert diverged["outcome"] == "failed" and abs(diverged["stopped_at_s"] - 0.0735) < 1e-3
    assert "fmi2DoStep failed at t = 0.073500 s" in diverged["error"]
    refused = by_case.loc["refused by the FMU"]
    assert (
        refused["outcome"] == "failed"
        and "tension_min_N = 600.0 must be below tension_max_N" in refused["error"]
    )
    completed = frame[frame["outcome"] == "completed"]
    assert len(completed) == 4 and completed["claims.pose_relative_error.measured"].notna().all()
    # a swept value keeps its type
    assert frame["components.controller.parameters.gamma"].dtype == "float64"
    assert len(set(frame["worker"])) == 2  # both workers took runs
    assert pl.read_parquet(tmp_path / "out" / "results.parquet").shape == frame.shape


def test_resume_runs_only_the_rows_that_are_missing(literal, tmp_path):
    sweep = load_sweep(write_sweep(tmp_path, literal, SIX_CASES))
    first = run_sweep(sweep, tmp_path / "out", workers=1, max_runs=2, progress=False)
    assert first.ran == 2
    with pytest.raises(SweepError, match="already exists: --resume"):
        run_sweep(sweep, tmp_path / "out", workers=1, progress=False)
    second = run_sweep(sweep, tmp_path / "out", workers=2, resume=True, progress=False)
    assert second.ran == 4 and second.skipped == 2
    ids = pd.read_parquet(tmp_path / "out" / "results.parquet")["run_id"].tolist()
    assert sorted(ids) == [f"c{i:03d}" for i in range(6)]


def test_samples_are_reproducible_from_their_seed(literal, tmp_path):
    body = """
[samples]
n = 5
seed = 7
[samples.parameters."components.controller.parameters.gamma"]
distribution = "log-uniform"
low = 5.0
high = 50.0
[samples.parameters."components.disturbance.scale"]
distribution = "normal"
mean = 0.1
std = 0.01
"""
    a = load_sweep(write_sweep(tmp_path, literal, body, "a"))
    b = load_sweep(write_sweep(tmp_path, literal, body, "b"))
    assert [r.overrides for r in a.runs] == [r.overrides for r in b.runs]
    gammas = [r.overrides["components.controller.parameters.gamma"] for r in a.runs]
    assert len(set(gammas)) == 5 and all(5.0 <= g <= 50.0 for g in gammas)


@pytest.mark.parametrize(
    "body, named",
    [
        ("bogus = 1\n[grid]\nstep_s = [5e-4]", "unknown key 'bogus'"),
        (
            '[grid]\n"components.plant.parameters.mass_kgg" = [1.0]',
            "'mass_kgg' is not a parameter of WDPRPlant (did you mean 'mass_kg'?)",
        ),
        (
            '[grid]\n"components.plant.parameters.mass_kg" = [1.0, -1.0]',
            "mass_kg = -1.0 is outside the allowed range [0.001, 1000.0] kg",
        ),
        (
            '[grid]\n"components.plant.parameters.geometry" = [1.0]',
            "geometry = 1.0 must be a string",
        ),
        (
            '[grid]\n"components.disturbance.moment_scale" = ["big"]',
            "components.disturbance.moment_scale = 'big' must be a finite number",
        ),
        ('[grid]\n"components.nothing.x" = [1]', "no component 'nothing'"),
        (
            '[samples]\nn = 3\n[samples.parameters."step_s"]\ndistribution = "gauss"',
            "distribution = 'gauss' is not one of",
        ),
        (
            '[samples]\nn = 0\n[samples.parameters."step_s"]\ndistribution = "uniform"\nlow = 1\nhigh = 2',
            "samples.n = 0 must be an integer >= 1",
        ),
        ("[grid]\nstop_time_s = [-1.0]", "stop_time_s = -1.0 must be a finite number > 0"),
        ("", "nothing to sweep"),
    ],
)
def test_a_bad_sweep_file_is_one_line_per_problem_exit_2_before_anything_runs(
    literal, tmp_path, body, named
):
    path = write_sweep(tmp_path, literal, body)
    out = tmp_path / "out"
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "orchestrator.commands.cli",
            "sweep",
            str(path),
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
    assert named in result.stderr and "Traceback" not in result.stderr
    assert not (out / "results.parquet").exists()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_a_running_scheduler_gets_every_row_once_when_a_worker_is_killed_mid_sweep(
    literal, tmp_path
):
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, "DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES": "5"}
    procs = [
        subprocess.Popen(
            [str(DASK), "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            env=env,
        )
    ]
    try:
        time.sleep(2)
        for _ in range(2):
            procs.append(
                subprocess.Popen(
                    [
                        str(DASK),
                        "worker",
                        address,
                        "--nthreads",
                        "1",
                        "--no-nanny",
                        "--no-dashboard",
                    ],
                    stdout=subprocess.DEVNULL,
                    stderr=subprocess.DEVNULL,
                    cwd=REPO,
                    env=env,
                )
            )
        body = (
            '[grid]\n"components.controller.parameters.gamma" = [10.0, 15.0, 20.0, 25.0, 30.0, 35.0, 40.0, 45.0]\n'
            '[set]\n"components.disturbance.scale" = 0.1\nstop_time_s = 0.5\n'
        )
        path = write_sweep(tmp_path, literal, body)
        out = tmp_path / "out"
        sweep = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "orchestrator.commands.cli",
                "sweep",
                str(path),
                "--scheduler",
                address,
                "--out",
                str(out),
                "--quiet",
            ],
            cwd=REPO,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        procs.append(sweep)
        deadline = time.monotonic() + 240
        while (
            not (out / "results.parquet").exists()
            and time.monotonic() < deadline
            and sweep.poll() is None
        ):
            time.sleep(0.05)
        assert (out / "results.parquet").exists(), "no run finished"
        os.kill(procs[1].pid, signal.SIGKILL)  # one worker dies, most likely inside its next run
        stdout, stderr = sweep.communicate(timeout=300)
        assert sweep.returncode == 0, stdout + stderr
        frame = pd.read_parquet(out / "results.parquet")
        assert sorted(frame["run_id"]) == [f"g{i:04d}" for i in range(8)]  # every run, once
        assert (frame["outcome"] == "completed").all()
        assert "a local cluster" not in stdout and address in stdout
    finally:
        for proc in procs:
            if proc.poll() is None:
                proc.send_signal(signal.SIGTERM)
        for proc in procs:
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
            for stream in (proc.stdout, proc.stderr):
                if stream is not None:
                    stream.close()


def test_a_scale_sets_each_of_its_keys_to_its_base_times_the_swept_value(literal, tmp_path):
    from orchestrator.sweep.runs import check_runs

    body = """
[scales.Kp_scale]
keys = ["components.controller.parameters.Kp[1]", "components.controller.parameters.Kp[3]"]
base = [3000.0, 12000.0]
[grid]
Kp_scale = [0.5, 2.0]
"""
    checked = check_runs(load_sweep(write_sweep(tmp_path, literal, body)))
    assert [
        (
            s.components["controller"].parameters["Kp[1]"],
            s.components["controller"].parameters["Kp[3]"],
        )
        for _, s, _ in checked
    ] == [(1500.0, 6000.0), (6000.0, 24000.0)]
    with pytest.raises(SweepError, match=r"scales\.bad\.base = \[1\.0\] must be 2 finite numbers"):
        load_sweep(
            write_sweep(
                tmp_path,
                literal,
                '[scales.bad]\nkeys = ["step_s", "stop_time_s"]\nbase = [1.0]\n[grid]\nbad = [1.0]',
                "bad",
            )
        )
