"""SSP packages: every shipped scenario exports to one that the SSP 1.0 schemas accept and FMPy's
reader sees as the scenario; running the export reproduces the scenario bit for bit; a
hand-written SSD of two FMUs wired otherwise runs; bad packages are one-line errors."""

from __future__ import annotations

import contextlib
import io
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.ssp.ssd import find_components, read_ssd

from orchestrator.commands.cli import main
from orchestrator.cosim.run import make_components, run_scenario
from orchestrator.cosim.scenario import check_wiring, load_scenario
from orchestrator.log.reader import read_run
from orchestrator.ssp.export import export_ssp
from orchestrator.ssp.load import load_ssp
from tests.orchestrator.conftest import SCENARIOS, short_scenario

SHIPPED = sorted(p.stem for p in SCENARIOS.glob("*.toml"))
REPO = SCENARIOS.parent


@pytest.mark.parametrize("name", SHIPPED)
def test_every_shipped_scenario_exports_to_a_package_the_ssp_schemas_and_fmpy_accept(
    name, built_fmus, tmp_path
):
    scenario = load_scenario(short_scenario(tmp_path, name, built_fmus))
    variant = sorted(scenario.variants)[0] if scenario.variants else None
    if any(spec.type == "pmac" for spec in scenario.components.values()):
        with pytest.raises(Exception, match="a pmac component has no FMU: SSP holds FMUs only"):
            export_ssp(scenario, variant, tmp_path / "x.ssp")
        return
    package = export_ssp(scenario, variant, tmp_path / f"{name}.ssp")
    ssd = read_ssd(str(package), validate=True)
    assert [c.name for c in find_components(ssd.system)] == scenario.order
    comps = make_components(scenario, variant, None)
    links = check_wiring(scenario, {n: (c.inputs, c.outputs) for n, c in comps.items()})
    assert sorted(
        (c.startElement, c.startConnector, c.endElement, c.endConnector)
        for c in ssd.system.connections
    ) == sorted(links)
    with zipfile.ZipFile(package) as archive:
        for component in find_components(ssd.system):
            archive.extract(component.source, tmp_path / "x")
            md = read_model_description(str(tmp_path / "x" / component.source))
            ports = {v.name for v in md.modelVariables if v.causality in ("input", "output")}
            assert {c.name for c in component.connectors if c.kind != "parameter"} == ports
            assert ports >= set(comps[component.name].inputs + comps[component.name].outputs)


def test_running_the_export_reproduces_the_scenario_bit_for_bit(built_fmus, tmp_path):
    scenario = load_scenario(short_scenario(tmp_path, "paper-6dof", built_fmus, stop_time_s=0.3))
    package = export_ssp(scenario, None, tmp_path / "paper-6dof.ssp")
    run_scenario(scenario, tmp_path / "toml.mcap")
    run_scenario(load_ssp(package), tmp_path / "ssp.mcap")
    toml, ssp = read_run(tmp_path / "toml.mcap"), read_run(tmp_path / "ssp.mcap")
    assert set(toml.topics) == set(ssp.topics) and len(toml.topics) == 7
    for topic, fields in toml.topics.items():
        assert set(fields) == set(ssp.topics[topic])
        for field, values in fields.items():
            assert np.array_equal(values, ssp.topics[topic][field], equal_nan=True), (topic, field)
    assert ssp.attachments["SystemStructure.ssd"].startswith(b"<?xml")


_HAND_WRITTEN = """<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"
    version="1.0" name="pose-driven-wrench">
  <ssd:System name="pose-driven-wrench">
    <ssd:Elements>
      <ssd:Component name="motion" type="application/x-fmu-sharedlibrary" source="resources/WDPRTrajectory.fmu">
        <ssd:ParameterBindings>
          <ssd:ParameterBinding>
            <ssd:ParameterValues>
              <ssv:ParameterSet version="1.0" name="motion">
                <ssv:Parameters>
                  <ssv:Parameter name="trajectory"><ssv:String value="prototype-1dof"/></ssv:Parameter>
                </ssv:Parameters>
              </ssv:ParameterSet>
            </ssd:ParameterValues>
          </ssd:ParameterBinding>
        </ssd:ParameterBindings>
      </ssd:Component>
      <ssd:Component name="wrench" type="application/x-fmu-sharedlibrary" source="resources/WDPRDisturbance.fmu">
        <ssd:ParameterBindings>
          <ssd:ParameterBinding>
            <ssd:ParameterValues>
              <ssv:ParameterSet version="1.0" name="wrench">
                <ssv:Parameters>
                  <ssv:Parameter name="d1"><ssv:Real value="0.5"/></ssv:Parameter>
                </ssv:Parameters>
              </ssv:ParameterSet>
            </ssd:ParameterValues>
          </ssd:ParameterBinding>
        </ssd:ParameterBindings>
      </ssd:Component>
    </ssd:Elements>
    <ssd:Connections>
{connections}
    </ssd:Connections>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0.0" stopTime="0.05"/>
</ssd:SystemStructureDescription>
"""


def _hand_written(tmp_path, built_fmus, connections: str, text: str = _HAND_WRITTEN) -> Path:
    path = tmp_path / "hand.ssp"
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("SystemStructure.ssd", text.replace("{connections}", connections))
        for fmu in ("WDPRTrajectory", "WDPRDisturbance"):
            archive.write(built_fmus[fmu], f"resources/{fmu}.fmu")
    return path


# the pose drives the wrench's "measured" inputs; its "desired" ones keep their start (0)
_POSE_TO_WRENCH = "\n".join(
    f'      <ssd:Connection startElement="motion" startConnector="{a}[{i}]" '
    f'endElement="wrench" endConnector="{b}[{i}]"/>'
    for a, b in (("Xd", "X"), ("dXd", "dX"))
    for i in range(1, 7)
)


def test_a_hand_written_ssd_of_two_fmus_wired_otherwise_runs(built_fmus, tmp_path):
    """No annotation: the step is the FMUs' default experiment's, the order that of Elements."""
    path = _hand_written(tmp_path, built_fmus, _POSE_TO_WRENCH)
    scenario = load_ssp(path)
    assert (scenario.order, scenario.step_s, scenario.stop_time_s) == (
        ["motion", "wrench"],
        5e-4,
        0.05,
    )
    out = tmp_path / "out"
    with contextlib.redirect_stdout(io.StringIO()):
        assert main(["run", str(path), "--out", str(out), "--quiet"]) == 0
    assert (out / "run.mcap").stat().st_size > 0
    # the log has no groups of these names: the wrench read back through the package's FMUs
    from orchestrator.cosim.master import Master

    comps = make_components(scenario, None, None)
    master = Master(
        scenario,
        comps,
        check_wiring(scenario, {n: (c.inputs, c.outputs) for n, c in comps.items()}),
    )
    master.initialize(0.0)
    for k in range(20):
        master.step(k * 5e-4, 5e-4)
        X, dX = comps["motion"].out_values[:6], comps["motion"].out_values[6:12]
        # eq. (34) with s = 1, e = X (its Xd unconnected: 0)
        expected = 0.5 + 2.0 * np.linalg.norm(X) + 3.0 * np.linalg.norm(dX)
        np.testing.assert_allclose(comps["wrench"].out_values, expected, rtol=1e-14)
    master.terminate()


def _cli_error(args: list[str]) -> str:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(args)
    assert code == 2, err.getvalue()
    lines = err.getvalue().strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err.getvalue(), err.getvalue()
    return lines[0]


def test_bad_packages_are_one_line_errors_naming_the_file_and_element(built_fmus, tmp_path):
    garbage = tmp_path / "garbage.ssp"
    garbage.write_bytes(b"not a zip at all" * 10)
    assert "not an SSP package (not a zip archive)" in _cli_error(["run", str(garbage)])
    good = _hand_written(tmp_path, built_fmus, _POSE_TO_WRENCH)
    cut = tmp_path / "cut.ssp"
    cut.write_bytes(good.read_bytes()[: len(good.read_bytes()) // 2])
    assert "cut.ssp: " in _cli_error(["run", str(cut)])
    empty = tmp_path / "empty.ssp"
    with zipfile.ZipFile(empty, "w") as archive:
        archive.writestr("other.txt", "x")
    assert "no SystemStructure.ssd in it" in _cli_error(["run", str(empty)])
    # the schema: a Connection without its endConnector
    bad = _hand_written(
        tmp_path,
        built_fmus,
        '      <ssd:Connection startElement="motion" startConnector="Xd[1]" endElement="wrench"/>',
    )
    message = _cli_error(["run", str(bad)])
    assert "SystemStructure.ssd line " in message and "endConnector" in message
    missing = _hand_written(
        tmp_path,
        built_fmus,
        '      <ssd:Connection startElement="motion" startConnector="Xd[1]" '
        'endElement="wrench" endConnector="Q[1]"/>',
    )
    assert "component 'wrench' has no connector 'Q[1]'" in _cli_error(["run", str(missing)])
    mismatch = _hand_written(
        tmp_path,
        built_fmus,
        '      <ssd:Connection startElement="motion" startConnector="trajectory" '
        'endElement="wrench" endConnector="X[1]"/>',
    )
    assert "motion.trajectory is String and wrench.X[1] is Real" in _cli_error(
        ["run", str(mismatch)]
    )
    nested = _hand_written(
        tmp_path,
        built_fmus,
        _POSE_TO_WRENCH,
        _HAND_WRITTEN.replace(
            "    </ssd:Elements>",
            '      <ssd:System name="inner"/>\n    </ssd:Elements>',
        ),
    )
    assert "a nested system (<System>) is not supported" in _cli_error(["run", str(nested)])
    assert "no such file" in _cli_error(["run", str(tmp_path / "none.ssp")])


def test_export_ssp_command_writes_a_package_and_refuses_a_scenario_of_variants_without_one(
    built_fmus, tmp_path
):
    scenario = short_scenario(tmp_path, "ablation", built_fmus)
    assert "has variants" in _cli_error(["export-ssp", str(scenario)])
    variant = sorted(load_scenario(scenario).variants)[0]
    out = tmp_path / "a.ssp"
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "orchestrator.commands.cli",
            "export-ssp",
            str(scenario),
            "--variant",
            variant,
            "--out",
            str(out),
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr
    assert read_ssd(str(out), validate=True).name == "ablation"
