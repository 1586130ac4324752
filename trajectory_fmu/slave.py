"""WDPRTrajectory: the desired motion as an FMI 2.0 co-simulation slave. Glue only: the motion is
``wdpr.trajectories``. A sampled block (fmu_runtime.sampled): after ``fmi2DoStep(t, h)`` the
outputs are the reference at t, the step's start; after ``fmi2ExitInitializationMode``, at the
start time. A master that steps the trajectory, then the controller, then the plant at each
communication point (the scenarios' order) gives the controller the reference at t, as the
paper's diagram does. The sample is also a compiled step (trajectory_fmu.native_step) that the
C layer runs without Python."""

from __future__ import annotations

import numpy as np
from pythonfmu.default_experiment import DefaultExperiment

from fmu_runtime.native import native_steps_enabled
from fmu_runtime.sampled import SampledBlock
from fmu_runtime.slave_base import Phase
from fmu_runtime.variables import VarType
from trajectory_fmu.variables import VARIABLES
from wdpr.trajectories import TRAJECTORIES, amplitudes_taken, trajectory_by_name

AMPLITUDES = ("translation_amplitude_m", "attitude_amplitude_rad")


class WDPRTrajectory(SampledBlock):
    """Xd, dXd, ddXd of a named sine trajectory (eq. 36 or the prototype's) at the step's start."""

    VARIABLES = VARIABLES
    description = "desired motion of the WDPR end effector: eq. (36) or the prototype's 1-DOF sine"
    author = "wdpr-cosim"
    version = "0.1.0"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=10.0, step_size=5e-4)

    def initialize(self) -> None:
        self._build()
        self._sample(self.time_s)

    def load_model_state(self, arrays: dict[str, np.ndarray]) -> None:
        """A state's parameters may be another instance's: build from them (its outputs are in
        the state)."""
        if self.phase in (Phase.stepping, Phase.terminated):
            self._build()

    def _build(self) -> None:
        name = str(self.value("trajectory"))
        if name not in TRAJECTORIES:
            self.refuse([f"trajectory = {name!r} is unknown; available: {sorted(TRAJECTORIES)}"])
        amplitudes = amplitudes_taken(name, {a: self.value(a) for a in AMPLITUDES})
        # Xd, dXd, ddXd are 18 consecutive Reals of the value table: the sampler writes there
        first = self._dense[self.position["Xd[1]"]][1]
        out = self.values[VarType.real][first : first + 18]
        trajectory = trajectory_by_name(name, **amplitudes)
        self._sample = trajectory.sampler(out)
        # the same sample as compiled code, which the C layer runs without Python
        self.native = None
        if native_steps_enabled():
            from trajectory_fmu.native_step import sine_plan

            self.native = sine_plan(trajectory, out)

    def step(self, t: float, h: float) -> None:
        self._sample(t)
