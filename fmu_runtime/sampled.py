"""The base of sampled, memory-less FMUs (the trajectory and the disturbance): their outputs after
``fmi2DoStep(t, h)`` are the values at t, the step's start, held over the step."""

from __future__ import annotations

import math

from fmu_runtime.slave_base import TIME_TOLERANCE_S, ArraySlave


class SampledBlock(ArraySlave):
    """A block that samples at the importer's communication points: a doStep within the time
    tolerance of the FMU's clock samples at ``currentCommunicationPoint`` itself, not at the
    clock's sum of step sizes (which drifts from k h by rounding, 1e-14 s in 2,000 steps, and
    would make the reference differ from the orchestrator's own block in the last bits)."""

    def do_step(self, current_time: float, step_size: float) -> bool:
        if math.isfinite(current_time) and abs(current_time - self.time_s) <= (
            TIME_TOLERANCE_S * max(1.0, abs(self.time_s))
        ):
            self.time_s = float(current_time)
        return super().do_step(current_time, step_size)
