"""What the run command prints around its runs: the note of a first run's compiling, the summary
line of a run, and the ablation table's share of the pd / computed_torque gap (from metrics
alone)."""

from __future__ import annotations

import math

from orchestrator.report.ablation import ablation_lines, gap_shares
from orchestrator.report.claims import AXES


def _metrics(rms: float, completed: bool = True, peak_N_m: float = 0.1) -> dict:
    return {
        "outcome": {"status": "completed" if completed else "failed"},
        "duration_s": 10.0 if completed else 0.5,
        "axes": {a: {"rms_error": rms} for a in AXES},
        "torque": {"peak_N_m": peak_N_m},
    }


def test_a_network_mode_halfway_between_the_baselines_recovers_half_the_gap():
    shares = gap_shares(
        {
            "pd": _metrics(4.0),
            "computed_torque": _metrics(2.0),
            "rbf_pd": _metrics(3.0, peak_N_m=0.12),
        }
    )
    assert shares[""]["defined"]
    assert shares[""]["shares"]["rbf_pd"] == [0.5] * 6
    assert math.isclose(shares[""]["torque_peak_vs_pd"]["rbf_pd"], 0.2)


def test_a_group_without_a_baseline_says_which_is_missing_or_which_stopped():
    shares = gap_shares(
        {
            "rbf_pd": _metrics(3.0),
            "pd-latency": _metrics(4.0, completed=False),
            "computed_torque-latency": _metrics(2.0),
            "rbf_pd-latency": _metrics(3.0),
        }
    )
    assert shares[""] == {"defined": False, "why": "no pd or computed_torque variant", "shares": {}}
    assert shares["latency"]["why"] == "pd stopped at 0.500 s"


def test_variants_that_are_not_controller_modes_have_no_share_line():
    results = {"lockstep": _metrics(1.0), "realtime": _metrics(1.0), "realtime-fifo": _metrics(1.0)}
    assert gap_shares(results) == {}
    lines = ablation_lines(results)
    assert len(lines) == 4 and not any("gap" in line for line in lines)


def test_a_run_that_never_settled_says_so_in_its_summary_line():
    from orchestrator.commands.run_summary import summary_lines

    failed = {"outcome": {"status": "failed", "detail": "plant: refused"}, "duration_s": 0.0}
    assert summary_lines("s", {**failed, "settled_at_s": None})[0].endswith("; not settled")
    assert summary_lines("s", {**failed, "settled_at_s": 0.25})[0].endswith("; settled at 0.25 s")


def test_a_kernel_cache_without_compiled_kernels_is_announced_as_a_first_run(tmp_path, monkeypatch):
    """The run command says that it compiles (half a minute or more) when the cache folder of
    the current kernel sources holds no kernel yet, and only then."""
    import wdpr.jit
    from orchestrator.commands.run import _cold_kernel_cache

    monkeypatch.setattr(wdpr.jit, "_USER_CACHE_DIR", str(tmp_path))
    folder = _cold_kernel_cache()
    assert folder is not None and folder.parent == tmp_path
    (folder / "kinematics_0123").mkdir(parents=True)
    assert _cold_kernel_cache() == folder  # a folder without an index is still cold
    (folder / "kinematics_0123" / "kinematics.wire_lengths-86.py311.nbi").write_bytes(b"")
    assert _cold_kernel_cache() is None
    monkeypatch.setattr(wdpr.jit.config, "DISABLE_JIT", 1)
    (folder / "kinematics_0123" / "kinematics.wire_lengths-86.py311.nbi").unlink()
    assert _cold_kernel_cache() is None  # nothing is compiled without the JIT
