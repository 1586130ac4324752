"""WDPRDisturbance: eq. (34)-(35) as an FMI 2.0 co-simulation slave. Glue only: the wrench is
``wdpr.disturbance.disturbance_into``. A sampled block (fmu_runtime.sampled): after
``fmi2DoStep(t, h)`` the outputs are the wrench of the inputs at t, the step's start. The
evaluation is also a compiled step (disturbance_fmu.native_step) that the C layer runs without
Python."""

from __future__ import annotations

import numpy as np
from pythonfmu.default_experiment import DefaultExperiment

from disturbance_fmu.variables import VARIABLES
from fmu_runtime.native import native_steps_enabled
from fmu_runtime.sampled import SampledBlock
from fmu_runtime.slave_base import Phase
from wdpr.disturbance import disturbance_into
from wdpr.jit import specialized


class WDPRDisturbance(SampledBlock):
    """Eq. (34)-(35): w_k = s_k (d1 + d2 |e| + d3 |e'|) (+ m g on z), e = X - Xd, from the
    inputs at the step's start."""

    VARIABLES = VARIABLES
    description = "external wrench on the wind-tunnel model: eq. (34)-(35), per-axis scaled"
    author = "wdpr-cosim"
    version = "0.1.0"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=10.0, step_size=5e-4)

    def initialize(self) -> None:
        self._build()
        self._evaluate(*self._args)

    def load_model_state(self, arrays: dict[str, np.ndarray]) -> None:
        if self.phase in (Phase.stepping, Phase.terminated):
            self._build()

    def _build(self) -> None:
        weight_N = (
            float(self.value("mass_kg")) * float(self.value("gravity_m_per_s2"))
            if bool(self.value("include_weight"))
            else 0.0
        )
        self._args = (
            self.view("Xd"),
            self.view("dXd"),
            self.view("X"),
            self.view("dX"),
            float(self.value("d1")),
            float(self.value("d2")),
            float(self.value("d3")),
            weight_N,
            self.view("axis_scales").copy(),
            self.view("w"),
        )
        self._evaluate = specialized(disturbance_into, *self._args)
        # the same evaluation as compiled code, which the C layer runs without Python
        self.native = None
        if native_steps_enabled():
            from disturbance_fmu.native_step import disturbance_plan

            self.native = disturbance_plan(*self._args)

    def step(self, t: float, h: float) -> None:
        self._evaluate(*self._args)
