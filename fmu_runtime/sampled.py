"""The base of sampled, memory-less FMUs (the trajectory and the disturbance): their outputs after
``fmi2DoStep(t, h)`` are the values at t, the step's start, held over the step."""

from __future__ import annotations

from fmu_runtime.slave_base import ArraySlave


class SampledBlock(ArraySlave):
    """A block that samples at the importer's communication points: a doStep within the time
    tolerance of the FMU's clock samples at ``currentCommunicationPoint`` itself, not at the
    clock's sum of step sizes (which drifts from k h by rounding, 1e-14 s in 2,000 steps, and
    would make the reference differ from the orchestrator's own block in the last bits)."""

    steps_at_communication_point = True
