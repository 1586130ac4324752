"""The paper's claims judged on a run: the verdict rules, and the default scenario end to end,
checked by a reader of run.mcap that uses only the mcap library and the documented definitions."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from orchestrator.report import claims as cl
from tests.orchestrator.conftest import short_scenario

REPO = Path(__file__).resolve().parents[2]


def test_holds_from_is_the_start_of_the_last_stretch_within_the_bound():
    t = np.arange(6.0)
    assert cl.holds_from(t, np.array([False, True, False, True, True, True])) == 3.0
    assert cl.holds_from(t, np.ones(6, dtype=bool)) == 0.0
    assert cl.holds_from(t, np.array([True] * 5 + [False])) is None


def test_a_bound_is_met_only_by_a_completed_run_and_only_from_the_claims_start():
    t = np.linspace(0, 1, 101)
    size = np.where(t < 0.01, 1.0, 0.01)  # out of the band only before 0.01 s
    late = cl.bound_verdict("c", "b", t, size, 0.025, "", from_s=0.02)
    assert late.met and late.measured == 0.01 and late.holds_from_s == 0.01
    assert not cl.bound_verdict("c", "b", t, size, 0.025, "").met  # from the start: the 1.0 counts
    assert not cl.bound_verdict("c", "b", t, size, 0.025, "", from_s=0.02, completed=False).met
    nan = cl.bound_verdict("c", "b", t, np.where(t > 0.5, np.nan, 0.0), 0.025, "")
    assert not nan.met and nan.holds_from_s is None  # a non-finite value is never within a bound


def _messages(path: Path) -> dict[str, list[dict]]:
    """The messages as the mcap reader and its protobuf decoder give them (google.protobuf)."""
    out: dict[str, list[dict]] = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, _, decoded in reader.iter_decoded_messages(
            topics=["/reference", "/plant/state", "/controller/rbf"]
        ):
            message = {
                field.name: getattr(decoded, field.name) for field in decoded.DESCRIPTOR.fields
            }
            out.setdefault(channel.topic, []).append(message)
    return {k: sorted(v, key=lambda m: m["t"]) for k, v in out.items()}


def test_default_run_prints_its_claims_and_an_independent_reader_gets_the_same_verdicts(
    built_fmus, tmp_path
):
    scenario = short_scenario(tmp_path, "paper-6dof", built_fmus, stop_time_s=1.2)
    out = tmp_path / "out"
    run = subprocess.run(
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
        timeout=600,
    )
    assert run.returncode == 0, run.stdout + run.stderr
    assert "the paper's simulation claims:" in run.stdout
    verdicts = {
        v["claim"]: v for v in json.loads((out / "metrics.json").read_text())["claims"]["verdicts"]
    }
    assert {
        "pose relative error",
        "pose-rate relative error",
        "compensation relative error after 0.02 s",
        "motor torques below the rated torque",
        "wire tensions stay positive (change little)",
    } <= set(verdicts)

    # the reader: raw MCAP, JSON, and docs/log-format.md's definitions
    msgs = _messages(out / "run.mcap")
    ref = {m["t"]: m for m in msgs["/reference"]}
    pose_rel = []
    for m in msgs["/plant/state"]:
        if m["t"] in ref:
            e = np.array(m["X"]) - np.array(ref[m["t"]]["Xd"])
            pose_rel.append(np.max(np.abs(e / np.r_[np.full(3, 0.2), np.full(3, np.pi / 6)])))
    pose = verdicts["pose relative error"]
    assert np.isclose(100 * max(pose_rel), pose["measured"], rtol=1e-9)
    assert pose["met"] == (max(pose_rel) <= 0.05)

    rbf = msgs["/controller/rbf"]
    t = np.array([m["t"] for m in rbf[:-1]])
    z_hat = np.array([m["z_hat"] for m in rbf[:-1]])  # applied over [t_k, t_k+1] ...
    zeta = np.array([m["zeta"] for m in rbf[1:]])  # ... measured over that step, logged at t_k+1
    # a run under 2 s: Z from half the run
    amplitude = np.max(np.abs(zeta[t >= 0.5 * t[-1]]), axis=0)
    rel = np.abs(z_hat - zeta) / amplitude
    comp = verdicts["compensation relative error after 0.02 s"]
    assert np.isclose(np.max(rel[t >= 0.02]), comp["measured"], rtol=1e-9)
    assert comp["met"] == (np.max(rel[t >= 0.02]) <= 0.025)
    outside = np.flatnonzero(np.max(rel, axis=1) > 0.025)
    assert np.isclose(t[outside[-1] + 1], comp["holds_from_s"])

    report = subprocess.run(
        [
            sys.executable,
            "-m",
            "orchestrator.commands.cli",
            "report",
            str(out / "run.mcap"),
            "--out",
            str(tmp_path / "again"),
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert report.returncode == 0, report.stderr
    table = [
        line
        for line in run.stdout.splitlines()
        if (line.startswith("  ") and "NOT MET" in line) or " met " in line
    ]
    # the same table from the log alone
    assert table and all(line in report.stdout for line in table)
