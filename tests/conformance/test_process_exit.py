"""pythonfmu 0.7.0 can abort at process exit ("corrupted double-linked list"); ours must not."""

from __future__ import annotations

import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from fmu_runtime.extract import extract_cached

REPO = Path(__file__).resolve().parents[2]
PROCESSES = 100


@pytest.mark.slow
def test_hundred_processes_that_load_run_and_free_every_fmu_all_exit_cleanly(fmu_paths):
    paths = [str(p) for p in fmu_paths.values()]
    for p in paths:
        extract_cached(p)  # one extraction, shared by all processes (and their compiled kernels)
    warm = subprocess.run(
        [sys.executable, "-m", "tests.conformance.exit_probe", *paths],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert warm.returncode == 0, warm.stderr[-2000:]

    def one(_):
        r = subprocess.run(
            [sys.executable, "-m", "tests.conformance.exit_probe", *paths],
            cwd=REPO,
            capture_output=True,
            text=True,
            timeout=300,
        )
        return r.returncode, r.stdout.strip(), r.stderr[-500:]

    with ThreadPoolExecutor(max_workers=2) as pool:
        results = list(pool.map(one, range(PROCESSES)))
    failures = [r for r in results if r[0] != 0 or r[1] != "ok"]
    assert not failures, f"{len(failures)} of {PROCESSES} processes failed, first: {failures[0]}"
