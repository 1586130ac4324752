"""WDPRPlant: the wire robot as an FMI 2.0 co-simulation slave. Glue only; physics in wdpr/."""

from __future__ import annotations

import numpy as np
from pythonfmu.default_experiment import DefaultExperiment

from fmu_runtime.errors import FmiCallError
from fmu_runtime.native import compiled_address, native_steps_enabled
from fmu_runtime.slave_base import ArraySlave
from fmu_runtime.variables import VarType
from plant_fmu.variables import N_WIRES, VARIABLES, WIRE_MODELS
from wdpr.equilibrium import set_initial_rate, static_equilibrium
from wdpr.errors import WdprError
from wdpr.model import build_model
from wdpr.plant import Plant

_OVERRIDES = {  # FMU parameter -> wdpr parameter-file key
    "mass_kg": "end_effector.mass_kg",
    "inertia_xx_kg_m2": "end_effector.inertia_xx_kg_m2",
    "inertia_yy_kg_m2": "end_effector.inertia_yy_kg_m2",
    "inertia_zz_kg_m2": "end_effector.inertia_zz_kg_m2",
    "motor_inertia_kg_m2": "drive.motor_inertia_kg_m2",
    "motor_damping_N_m_s_per_rad": "drive.motor_damping_N_m_s_per_rad",
    "screw_lead_m": "drive.screw_lead_m",
    "wire_EA_N": "wire.axial_stiffness_EA_N",
    "wire_damping_N_s_per_m": "wire.damping_N_s_per_m",
    "gravity_m_per_s2": "environment.gravity_m_per_s2",
    "elastic_substep_s": "integration.elastic_substep_s",
    "rigid_substep_s": "integration.rigid_substep_s",
}


class WDPRPlant(ArraySlave):
    """Motors + ball screws + 8 wires + end effector of the WDPR (see wdpr.dynamics_*)."""

    VARIABLES = VARIABLES
    description = (
        "6-DOF, 8-wire wire-driven parallel robot: motors, ball screws, wires, end effector"
    )
    author = "wdpr-cosim"
    version = "0.1.0"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=10.0, step_size=1e-3)

    def initialize(self) -> None:
        self.plant, self.tau_hold = self._build()
        self._slack = np.zeros(2, dtype=np.int64)  # [published slack bits, bits of the last step]
        self.view("tau_hold")[:] = self.tau_hold
        self._bind()
        self._publish()

    def _bind(self) -> None:
        """The step's inputs and outputs as views into the value table, looked up once; and the
        compiled step's argument table over the same arrays, or else the Python step's entry
        point bound now rather than in the first step (18 ms from numba's cache)."""
        self._tau, self._w_ext, self._out = self.view("tau"), self.view("w_ext"), self._outputs
        kind, i = self._dense[self.position["n_slack"]]
        self._n_slack = (self.values[kind], i)
        self.native = None
        if native_steps_enabled():
            from plant_fmu.native_step import argument_table, plant_step

            self.native = (
                compiled_address(plant_step),
                argument_table(
                    self.plant, self._tau, self._w_ext, self._out, self._slack, self.values[kind], i
                ),
            )
        else:
            self.plant.bind_outputs(self._out)

    def _build(self) -> tuple[Plant, np.ndarray]:
        wire_model = self.value("wire_model")
        problems = []
        if wire_model not in WIRE_MODELS:
            problems.append(f"wire_model = {wire_model!r} is not one of {WIRE_MODELS}")
        if self.value("pretension_min_N") >= self.value("pretension_max_N"):
            problems.append(
                f"pretension_min_N = {self.value('pretension_min_N')} must be below "
                f"pretension_max_N = {self.value('pretension_max_N')}"
            )
        geometry, params = self.core_inputs(_OVERRIDES, problems)
        if geometry is not None and len(geometry.frame_points_m) != N_WIRES:
            problems.append(
                f"geometry = {self.value('geometry')!r} has {len(geometry.frame_points_m)} wires; "
                f"this FMU's wire outputs (theta, T, L, ...) are {N_WIRES}"
            )
        self.refuse(problems)
        assert geometry is not None and params is not None  # refuse() raised otherwise
        rigid = wire_model == "rigid"
        model = build_model(geometry, params)
        pose0 = self.view("X0").copy()
        try:
            eq = static_equilibrium(
                model, pose0, rigid, self.value("pretension_min_N"), self.value("pretension_max_N")
            )
        except WdprError as exc:
            raise FmiCallError(f"fmi2ExitInitializationMode: {exc}") from exc
        substep = (
            params.integration.rigid_substep_s if rigid else params.integration.elastic_substep_s
        )
        if rigid and eq.negative_wires:
            self.warn(
                f"rigid wires: {eq.negative_wires} of {N_WIRES} wires push at the initial pose "
                f"(tensions {np.round(eq.tension0_N, 2).tolist()} N)"
            )
        self.log(
            f"initial equilibrium at X0 = {pose0.tolist()}: tensions {np.round(eq.tension0_N, 3).tolist()} N, "
            f"holding torques {np.round(eq.tau0_N_m, 5).tolist()} N.m ({wire_model} wires)"
        )
        y0 = eq.y0.copy()
        set_initial_rate(y0, model, rigid, self.view("dX0").copy())
        plant = Plant(model, y0, eq.rest0_m, rigid, substep)
        plant.set_inputs(eq.tau0_N_m, np.zeros(6))
        return plant, eq.tau0_N_m

    def step(self, t: float, h: float) -> None:
        self._finish(t, h, self.plant.step_and_write(h, self._tau, self._w_ext, self._out))

    def finish_step(self, t: float, h: float) -> None:
        self._finish(t, h, int(self._slack[1]))

    def _finish(self, t: float, h: float, bits: int) -> None:
        if bits < 0:
            raise FmiCallError(
                f"fmi2DoStep: the plant diverged: its state or tensions became non-finite between "
                f"t = {t:.6f} s and {t + h:.6f} s (inputs tau = {np.round(self._tau, 4).tolist()} N.m)"
            )
        self._publish_slack(bits)

    def _publish(self) -> None:
        self.plant.write_outputs(self._out)
        self._publish_slack(self.plant.slack_bits())

    def _publish_slack(self, bits: int) -> None:
        """n_slack, and a warning when a wire that was taut went slack (or, rigid, pushes)."""
        store, i = self._n_slack
        store[i] = bits.bit_count()
        new = bits & ~int(self._slack[0])
        if new:
            kind = "negative tension (rigid wires push)" if self.plant.rigid else "slack"
            wires = [w + 1 for w in range(N_WIRES) if new >> w & 1]
            self.warn(f"t = {self.plant.time_s:.6f} s: wire(s) {wires} {kind}")
        self._slack[0] = bits

    @property
    def _outputs(self) -> np.ndarray:
        """X, dX, theta, dtheta, T, L: contiguous in the table, filled by one core call."""
        block = self._views.get("outputs")
        if block is None:
            first = self._dense[self.position["X[1]"]][1]
            block = self._views["outputs"] = self.values[VarType.real][
                first : first + 12 + 4 * N_WIRES
            ]
        return block

    def model_state(self) -> dict[str, np.ndarray]:
        if not hasattr(self, "plant"):
            return {}
        slack = np.array([int(self._slack[0]) >> w & 1 for w in range(N_WIRES)], dtype=float)
        return {"plant": self.plant.get_state(), "slack": slack, "tau_hold": self.tau_hold}

    def load_model_state(self, arrays: dict[str, np.ndarray]) -> None:
        if "plant" not in arrays:
            self.__dict__.pop("plant", None)
            return
        self.plant, _ = self._build()
        self._slack = np.array(
            [sum(1 << w for w in range(N_WIRES) if arrays["slack"][w]), 0], dtype=np.int64
        )
        self._bind()
        self.plant.set_state(arrays["plant"])
        self.tau_hold = arrays["tau_hold"]
