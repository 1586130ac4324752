"""A packaged FMU is built when missing and rebuilt when its sources changed, never run stale."""

from __future__ import annotations

import zipfile

from fmu_runtime import build
from fmu_runtime.build import SOURCES_FILE, build_inputs_digest, is_current
from orchestrator.cosim import run
from orchestrator.cosim.run import fmu_path


def _record_other_sources(fmu):
    """Rewrite the FMU as if it had been built before an edit of its sources."""
    with zipfile.ZipFile(fmu) as src:
        items = [(i, src.read(i)) for i in src.infolist()]
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as dst:
        for info, data in items:
            dst.writestr(
                info, b"0" * 64 + b"\n" if info.filename == f"resources/{SOURCES_FILE}" else data
            )


def test_a_packaged_fmu_is_built_when_missing_and_rebuilt_when_built_from_other_sources(
    monkeypatch, tmp_path, capsys
):
    monkeypatch.setattr(run, "DIST", tmp_path)
    script = run.REPO / "controller_fmu" / "RBFAdaptivePD.py"
    path = fmu_path("RBFAdaptivePD")
    assert "it is missing" in capsys.readouterr().err and is_current(path, script)
    built_at = path.stat().st_mtime_ns
    # current: left alone
    assert fmu_path("RBFAdaptivePD") == path and path.stat().st_mtime_ns == built_at
    assert capsys.readouterr().err == ""
    _record_other_sources(path)
    assert not is_current(path, script)
    fmu_path("RBFAdaptivePD")
    assert "its sources changed" in capsys.readouterr().err and is_current(path, script)


def test_the_build_inputs_digest_follows_every_packed_file_but_not_compiled_caches(
    monkeypatch, tmp_path
):
    folder = tmp_path / "slave"
    (folder / "__pycache__").mkdir(parents=True)
    (folder / "law.py").write_text("GAIN = 1\n")
    (folder / "__pycache__" / "law.cpython-311.pyc").write_bytes(b"a")
    monkeypatch.setattr(build, "REPO", tmp_path)
    monkeypatch.setattr(build, "project_folders", lambda script: [folder])
    before = build_inputs_digest(folder / "law.py")
    (folder / "__pycache__" / "law.cpython-311.pyc").write_bytes(b"b")
    (folder / "kernel.nbi").write_bytes(b"cache")
    assert build_inputs_digest(folder / "law.py") == before
    (folder / "law.py").write_text("GAIN = 2\n")
    assert build_inputs_digest(folder / "law.py") != before
