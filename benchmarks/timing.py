"""What the benchmarks share: medians of repeated timings, and an FMU opened for raw calls."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave

from fmu_runtime.extract import extract_cached


def median_us(fn, calls: int) -> float:
    """Median wall time of one call of ``fn``, in microseconds, over ``calls`` calls."""
    times = np.empty(calls)
    for k in range(calls):
        start = time.perf_counter()
        fn()
        times[k] = time.perf_counter() - start
    return float(np.median(times) * 1e6)


def repeat_medians_us(fn, repeats: int, calls: int) -> list[float]:
    """One median per repeat, after a warm-up call (compile, caches)."""
    fn()
    return [median_us(fn, calls) for _ in range(repeats)]


def summary(label: str, medians: list[float], width: int = 36, digits: int = 2) -> str:
    return (
        f"{label:<{width}} median {np.median(medians):8.{digits}f} us   "
        f"(repeats {min(medians):.{digits}f} .. {max(medians):.{digits}f})"
    )


def open_initialized_fmu(path: Path, parameters: dict[str, float] | None = None):
    """(FMU2Slave after initialisation, model description, value references by name)."""
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(
        guid=md.guid,
        unzipDirectory=str(extract_cached(path)),
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="bench",
    )
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    for name, value in (parameters or {}).items():
        fmu.setReal([vr[name]], [value])
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    return fmu, md, vr
