import subprocess
import sys

import pytest

from orchestrator.commands.cli import main
from wdpr.feasibility import trajectory_feasibility
from wdpr.geometry import load_geometry
from wdpr.model import build_model
from wdpr.params import load_physical_params, with_overrides
from wdpr.trajectories import prototype_1dof


def test_feasibility_command_prints_the_share_the_core_computes(capsys):
    assert (
        main(
            ["feasibility", "--geometry", "table1", "--trajectory", "prototype-1dof", "--mass", "5"]
        )
        == 0
    )
    out = capsys.readouterr().out
    params = with_overrides(load_physical_params(), {"end_effector.mass_kg": 5.0})
    report = trajectory_feasibility(
        build_model(load_geometry("table1"), params), prototype_1dof(), 5.0, 500.0
    )
    assert f"{100 * report.feasible_share:.1f}%" in out
    assert f"{report.min_margin_N:.2f} N" in out
    assert "mass 5 kg, 5 N <= T <= 500 N" in out


def test_feasibility_command_rejects_bad_mass_with_a_message_naming_it(capsys):
    assert main(["feasibility", "--mass", "-1"]) == 2
    err = capsys.readouterr().err
    assert "end_effector.mass_kg = -1.0 is out of range; allowed (0, 1000] kg" in err


def test_feasibility_command_rejects_inverted_tension_bounds(capsys):
    assert main(["feasibility", "--geometry", "feasible", "--t-min", "50", "--t-max", "10"]) == 2
    assert (
        "tension bounds [50.0, 10.0] N must satisfy 0 <= T_min < T_max" in capsys.readouterr().err
    )


def test_console_script_is_installed_and_shows_help():
    result = subprocess.run(
        [sys.executable, "-m", "orchestrator.commands.cli", "feasibility", "--help"],
        capture_output=True,
        text=True,
        check=True,
    )
    assert "--trajectory" in result.stdout


def test_the_parser_is_built_without_numba_scipy_or_the_cosimulation_and_still_lists_choices():
    probe = (
        "import sys; from orchestrator.commands.cli import build_parser; "
        "parser = build_parser(); "
        "print(sorted(m for m in ('numba', 'scipy', 'fmpy', 'orchestrator.cosim.run') "
        "if m in sys.modules))"
    )
    result = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, check=True
    )
    assert result.stdout.strip() == "[]"
    # the trajectories' names are read when a value is checked or a help printed
    helped = subprocess.run(
        [sys.executable, "-m", "orchestrator.commands.cli", "feasibility", "--help"],
        capture_output=True,
        text=True,
        check=True,
    )
    assert "paper-6dof, prototype-1dof" in helped.stdout
    with pytest.raises(SystemExit):
        main(["feasibility", "--trajectory", "nope"])


def test_unknown_geometry_is_refused_by_the_parser():
    with pytest.raises(SystemExit):
        main(["feasibility", "--geometry", "nope"])


def test_an_output_folder_that_cannot_be_made_is_a_clear_error(tmp_path, capsys):
    (tmp_path / "a_file").write_text("")
    assert (
        main(["run", "prototype-1dof", "--out", str(tmp_path / "a_file" / "out"), "--quiet"]) == 2
    )
    err = capsys.readouterr().err
    assert "--out" in err and "cannot create the output folder (Not a directory)" in err


def test_fmu_messages_that_differ_only_in_their_numbers_are_one_kind():
    from orchestrator.commands.run import message_kind

    same = [
        message_kind("plant", 1, f"t = {t} s: wire(s) {w} negative tension (rigid wires push)")
        for t, w in (("0.000000", "[8]"), ("0.073500", "[3, 4, 5, 8]"), ("1.5e-05", "[1]"))
    ]
    assert len(set(same)) == 1
    assert message_kind("plant", 1, "t = 0.1 s: wire(s) [8] slack") not in same
    assert (
        message_kind("plant", 3, "t = 0.000000 s: wire(s) [8] negative tension (rigid wires push)")
        not in same
    )
    assert (
        message_kind(
            "controller", 1, "t = 0.000000 s: wire(s) [8] negative tension (rigid wires push)"
        )
        not in same
    )


@pytest.mark.parametrize("command", ["report", "export", "recover"])
@pytest.mark.parametrize(
    "content, named",
    [(None, "no such file"), (b"", "not an MCAP file"), (b"t,x\n0,1\n", "not an MCAP file")],
)
def test_a_log_command_on_a_missing_or_foreign_file_is_one_line_and_exit_2(
    tmp_path, capsys, command, content, named
):
    path = tmp_path / "run.mcap"
    if content is not None:
        path.write_bytes(content)
    assert main([command, str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and named in err and str(path) in err
    # nothing written
    assert sorted(p.name for p in tmp_path.iterdir()) == ([] if content is None else ["run.mcap"])


@pytest.mark.parametrize("port", ["70000", "-1", "x"])
def test_pmac_sim_refuses_a_port_outside_0_to_65535(port):
    out = subprocess.run(
        [sys.executable, "-m", "orchestrator.commands.cli", "pmac-sim", "--port", port],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert (
        out.returncode == 2
        and "a TCP port is an integer in 0..65535" in out.stderr
        and "Traceback" not in out.stderr
    )


def test_pmac_sim_on_a_port_in_use_is_one_line_and_exit_2():
    import socket

    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        out = subprocess.run(
            [
                sys.executable,
                "-m",
                "orchestrator.commands.cli",
                "pmac-sim",
                "--host",
                "127.0.0.1",
                "--port",
                str(port),
                "--lockstep",
            ],
            capture_output=True,
            text=True,
            timeout=300,
        )
    assert out.returncode == 2 and f"cannot listen on 127.0.0.1 port {port}" in out.stderr, (
        out.stdout + out.stderr
    )
    assert "Traceback" not in out.stderr
