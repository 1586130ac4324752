"""The CLI's one rule, walked through a table of bad inputs: each is one line on stderr naming
the thing (its value and what is allowed, where there is a value), exit 2, no traceback, no
"running" line and nothing written. The command is the real one (orchestrator.commands.cli.main, what
the ``wdpr-cosim`` script calls), in this process for speed; tests/test_cli.py runs it as a
subprocess."""

from __future__ import annotations

from pathlib import Path

import pytest

from orchestrator.commands.cli import main
from tests.orchestrator.conftest import short_scenario

# (name, how the default scenario's text changes, what stderr must contain)
SCENARIO_CASES = [
    ("stop time infinite", ("stop_time_s = 0.2", "stop_time_s = inf"), "stop_time_s = inf"),
    ("stop time negative", ("stop_time_s = 0.2", "stop_time_s = -1.0"), "stop_time_s = -1.0"),
    ("step a string", ("step_s = 5e-4", 'step_s = "fast"'), "step_s = 'fast'"),
    ("step longer than the run", ("step_s = 5e-4", "step_s = 0.5"), "step_s = 0.5 is longer"),
    ("unknown top key", ('name = "paper-6dof"', 'name = "x"\nstep = 1'), "unknown key 'step'"),
    ("algorithm", ('algorithm = "gauss-seidel"', 'algorithm = "newton"'), "algorithm = 'newton'"),
    (
        "order twice",
        ('"controller", "plant"]', '"controller", "plant", "plant"]'),
        "order names 'plant' 2 times",
    ),
    ("order unknown", ('"controller", "plant"]', '"controller", "plant", "x"]'), "order names 'x'"),
    ("component type", ('type = "disturbance"', 'type = "magic"'), "type = 'magic' is not one of"),
    (
        "connection malformed",
        ('"controller.tau -> plant.tau"', '"controller.tau => plant.tau"'),
        "must read 'source.port -> target.port'",
    ),
    (
        "connection to no component",
        ('"controller.tau -> plant.tau"', '"controller.tau -> plnat.tau"'),
        "no component 'plnat' (did you mean 'plant'?)",
    ),
    (
        "connection to no port",
        ('"controller.tau -> plant.tau"', '"controller.tau -> plant.torque"'),
        "torque",
    ),
    ("disturbance mass", ("moment_scale = 0.1", "mass_kg = -1.0"), "mass_kg = -1.0"),
    ("disturbance coefficients", ("moment_scale = 0.1", "coefficients = [1, 2]"), "3 numbers"),
    ("disturbance scale", ("moment_scale = 0.1", 'moment_scale = "x"'), "moment_scale = 'x'"),
    (
        "disturbance both scales",
        ("moment_scale = 0.1", "moment_scale = 0.1\naxis_scales = [1, 1, 1, 1, 1, 1]"),
        "either axis_scales or force_scale / moment_scale",
    ),
    ("trajectory", ('trajectory = "paper-6dof"', 'trajectory = "circle"'), "circle"),
    (
        "option of another type",
        ('trajectory = "paper-6dof"', 'trajectory = "paper-6dof"\nrt_priority = 10'),
        "unknown key 'rt_priority' for a trajectory component",
    ),
    ("fmu parameter unknown", ("gamma = 300.0", "gama = 300.0"), "did you mean 'gamma'?"),
    ("fmu parameter type", ("gamma = 300.0", 'gamma = "fast"'), "gamma = 'fast'"),
    ("fmu parameter range", ("gamma = 300.0", "gamma = -300.0"), "gamma = -300.0"),
    ("fmu wire model", ('wire_model = "rigid"', 'wire_model = "springy"'), "springy"),
    (
        "fmu geometry",
        ('geometry = "feasible", wire_model', 'geometry = "nope", wire_model'),
        "parameters.geometry: geometry 'nope' is unknown; available:",
    ),
    (
        "log every",
        ('algorithm = "gauss-seidel"', 'algorithm = "gauss-seidel"\nlog_every = 0'),
        "log_every = 0",
    ),
    (
        "log compression",
        ('algorithm = "gauss-seidel"', 'algorithm = "gauss-seidel"\nlog_compression = "gzip"'),
        "log_compression = 'gzip'",
    ),
    (
        "log encoding",
        ('algorithm = "gauss-seidel"', 'algorithm = "gauss-seidel"\nlog_encoding = "cbor"'),
        "log_encoding = 'cbor' must be one of ['protobuf', 'json']",
    ),
    (
        "variant of no component",
        ('algorithm = "gauss-seidel"', 'algorithm = "gauss-seidel"\n[variants.v.plnat]\nx = 1'),
        "variants.v: no component 'plnat'",
    ),
    ("not toml", ('name = "paper-6dof"', "name = = 1"), "not valid TOML"),
    ("fmu missing", ('WDPRPlant.fmu"', 'Gone.fmu"'), "Gone.fmu does not exist"),
]


def _run(argv: list[str], capsys) -> tuple[int, str, str]:
    code = main(argv)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def _one_line_refusal(code: int, out: str, err: str, expected: str) -> None:
    lines = err.strip().splitlines()
    assert code == 2, (code, err)
    assert len(lines) == 1, err
    assert expected in lines[0], err
    assert "Traceback" not in err and "running" not in out


@pytest.mark.parametrize(
    ("change", "expected"),
    [(c, e) for _, c, e in SCENARIO_CASES],
    ids=[n for n, _, _ in SCENARIO_CASES],
)
def test_a_bad_scenario_is_one_line_exit_2_and_nothing_written(
    built_fmus, tmp_path, capsys, change, expected
):
    path = short_scenario(tmp_path, "paper-6dof", built_fmus, **dict([change]))
    assert change[1] in path.read_text()  # the case changes what it says it changes
    out_dir = tmp_path / "out"
    code, out, err = _run(["run", str(path), "--out", str(out_dir), "--quiet"], capsys)
    _one_line_refusal(code, out, err, expected)
    assert not out_dir.exists()


def _files(tmp_path: Path) -> dict[str, Path]:
    text = tmp_path / "notes.mcap"
    text.write_text("not an MCAP file\n")
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    latin = tmp_path / "latin.toml"
    latin.write_bytes('name = "caf\xe9"\n'.encode("latin-1"))
    typo = tmp_path / "typo.toml"
    packaged = Path(__file__).resolve().parents[2] / "scenarios" / "paper-6dof.toml"
    typo.write_text(packaged.read_text().replace('"WDPRPlant"', '"WDPRPlnat"'))
    sweep = tmp_path / "bad-sweep.toml"
    sweep.write_text('name = "s"\nscenario = "paper-6dof"\n[grid]\n"stop_time_s" = 1.0\n')
    return {"text": text, "empty": empty, "latin": latin, "sweep": sweep, "typo": typo}


OTHER_CASES = [
    ("scenario unknown", ["run", "no-such-scenario"], "neither a file nor a packaged scenario"),
    ("variant unknown", ["run", "paper-6dof", "--variant", "nope"], "'nope'; it has no variants"),
    (
        "variant typo",
        ["run", "ablation", "--variant", "rbf"],
        "'rbf'; variants: ['computed_torque'",
    ),
    ("scenario not utf-8", ["run", "{latin}"], "not UTF-8 text"),
    ("fmu name", ["run", "{typo}"], "(did you mean 'WDPRPlant'?)"),
    ("live port too high", ["run", "--live", "--live-port", "70000"], "'70000': a TCP port"),
    ("live port negative", ["run", "--live", "--live-port", "-1"], "'-1': a TCP port"),
    ("report missing", ["report", "{tmp}/missing.mcap"], "missing.mcap: no such file"),
    ("report a folder", ["report", "{tmp}"], "a folder, not a log file"),
    ("report not mcap", ["report", "{text}"], "not an MCAP file"),
    ("report empty", ["report", "{empty}"], "empty.mcap"),
    ("export missing", ["export", "{tmp}/missing.mcap"], "no such file"),
    ("export not mcap", ["export", "{text}"], "not an MCAP file"),
    ("recover missing", ["recover", "{tmp}/missing.mcap"], "no such file"),
    ("recover not mcap", ["recover", "{text}"], "not an MCAP file"),
    ("sweep missing", ["sweep", "{tmp}/missing.toml"], "missing.toml"),
    ("sweep bad", ["sweep", "{sweep}", "--out", "{tmp}/out"], "grid"),
    ("sweep no scenario", ["sweep", "{empty}"], "no scenario key"),
    ("sweep report missing", ["sweep-report", "{tmp}/no-sweep"], "no-sweep"),
    ("pmac port too high", ["pmac-sim", "--port", "70000"], "'70000': a TCP port"),
    ("pmac port not a number", ["pmac-sim", "--port", "abc"], "'abc': a TCP port"),
    ("pmac rt priority", ["pmac-sim", "--rt-priority", "500"], "500"),
    ("feasibility mass", ["feasibility", "--mass", "-1"], "mass"),
    ("feasibility geometry", ["feasibility", "--geometry", "nope"], "nope"),
    ("no such command", ["fly"], "invalid choice: 'fly'"),
]


@pytest.mark.parametrize(
    ("argv", "expected"), [(a, e) for _, a, e in OTHER_CASES], ids=[n for n, _, _ in OTHER_CASES]
)
def test_a_bad_option_file_or_port_is_one_line_exit_2_and_nothing_written(
    tmp_path, capsys, monkeypatch, argv, expected
):
    files = {k: str(v) for k, v in _files(tmp_path).items()}
    argv = [a.format(tmp=tmp_path, **files) for a in argv]
    before = sorted(p.name for p in tmp_path.iterdir())
    monkeypatch.chdir(tmp_path)  # a default output folder (results/...) would appear here
    try:
        code, out, err = _run(argv, capsys)
    except SystemExit as exc:  # argparse's own refusals: usage, then one error line
        code, captured = int(exc.code or 0), capsys.readouterr()
        out, err = captured.out, captured.err.strip().splitlines()[-1]
    _one_line_refusal(code, out, err, expected)
    assert sorted(p.name for p in tmp_path.iterdir()) == before


def test_the_table_holds_at_least_forty_bad_inputs():
    assert len(SCENARIO_CASES) + len(OTHER_CASES) >= 40
