"""RBFAdaptivePD: the paper's controller as an FMI 2.0 co-simulation slave. Glue only; the law is
wdpr.controller.control_step."""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
from pythonfmu.default_experiment import DefaultExperiment

from controller_fmu.variables import N_WIRES, NOMINAL_PARAMETERS, VARIABLES
from fmu_runtime.errors import FmiCallError
from fmu_runtime.native import compiled_address, native_steps_enabled
from fmu_runtime.slave_base import ArraySlave
from fmu_runtime.variables import VarType
from wdpr.controller import control_step, make_gains
from wdpr.controller_options import MODES, N_NODES, RBF_INPUTS, TENSION_HANDLING
from wdpr.jit import specialized
from wdpr.model import build_model
from wdpr.uncertainty import MEMORY_SIZE, new_memory

if TYPE_CHECKING:
    from wdpr.controller import ControllerGains
    from wdpr.model import PlantModel


class RBFAdaptivePD(ArraySlave):
    """tau = (J^T)^+ [A0 (Xd'' - Kd e' - Kp e) + B0 X' + C0 - z_hat], z_hat = Xi^T Theta([e; e'])."""

    VARIABLES = VARIABLES
    description = (
        "RBF-neural-network adaptive PD controller for the 8-wire WDPR (eq. 11-15, 26-27, 33)"
    )
    author = "wdpr-cosim"
    version = "0.1.0"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=10.0, step_size=5e-4)

    def initialize(self) -> None:
        self.gains, self.model = self._build()
        self.xi = np.zeros((N_NODES, 6))
        self.memory = new_memory()
        self._counters = np.zeros(2)  # [saturated steps, 1 while the tensions are infeasible]
        self._bind()

    def _bind(self) -> None:
        """The law's arguments as views into the value table, looked up once; and the compiled
        step's argument table over the same arrays, or else the Python step's entry point."""
        self._inputs = tuple(self.view(n) for n in ("Xd", "dXd", "ddXd", "X", "dX", "dtheta"))
        self._results = tuple(self.view(n) for n in ("tau", "T_cmd", "z_hat", "e", "zeta"))
        self._tau = self._results[0]
        real, boolean = self.values[VarType.real], self.values[VarType.boolean]
        kinds = [
            self._dense[self.position[n]]
            for n in ("weight_norm", "tension_margin_N", "tensions_feasible", "saturated")
        ]
        assert [k for k, _ in kinds] == [
            VarType.real,
            VarType.real,
            VarType.boolean,
            VarType.boolean,
        ], kinds
        self._scalar_outputs = [
            (real, kinds[0][1]),
            (real, kinds[1][1]),
            (boolean, kinds[2][1]),
            (boolean, kinds[3][1]),
        ]
        # the law's results when a compiled step leaves the rest to finish_step
        self._last = np.zeros(5)
        self.native, self._control = None, None
        if native_steps_enabled():
            from controller_fmu.native_step import argument_table, controller_step

            at = np.array([i for _, i in kinds], dtype=np.float64)
            self.native = (
                compiled_address(controller_step),
                argument_table(
                    self._inputs,
                    self.xi,
                    self.memory,
                    self._results,
                    real,
                    boolean,
                    at,
                    self._counters,
                    self._last,
                    self.gains,
                    self.model,
                ),
            )
        else:
            self._control = self._python_entry()

    def _python_entry(self) -> Callable[..., Any]:
        """The law's compiled entry point for the Python step (20 ms from numba's cache)."""
        return specialized(
            control_step,
            *self._inputs,
            self.xi,
            self.memory,
            self.gains,
            self.model,
            1e-3,
            *self._results,
        )

    def _build(self) -> tuple[ControllerGains, PlantModel]:
        problems = []
        mode, handling = self.value("mode"), self.value("tension_handling")
        if mode not in MODES:
            problems.append(f"mode = {mode!r} is not one of {MODES}")
        if self.value("rbf_inputs") not in RBF_INPUTS:
            problems.append(f"rbf_inputs = {self.value('rbf_inputs')!r} is not one of {RBF_INPUTS}")
        if handling not in TENSION_HANDLING:
            problems.append(f"tension_handling = {handling!r} is not one of {TENSION_HANDLING}")
        if self.value("tension_min_N") >= self.value("tension_max_N"):
            problems.append(
                f"tension_min_N = {self.value('tension_min_N')} must be below "
                f"tension_max_N = {self.value('tension_max_N')}"
            )
        for name in ("Kp", "Kd"):  # e'' + Kd e' + Kp e = 0 decays on every axis only with both > 0
            for i, gain in enumerate(self.view(name), start=1):
                if not gain > 0.0:
                    problems.append(
                        f"{name}[{i}] = {float(gain)!r} must be > 0 (the error dynamics of eq. 33 are "
                        "stable only with every Kp and Kd positive)"
                    )
        geometry, params = self.core_inputs(NOMINAL_PARAMETERS, problems)
        if geometry is not None and len(geometry.frame_points_m) != N_WIRES:
            problems.append(
                f"geometry = {self.value('geometry')!r} has {len(geometry.frame_points_m)} wires; "
                f"this FMU's tau and T_cmd are {N_WIRES}"
            )
        self.refuse(problems)
        assert geometry is not None and params is not None  # refuse() raised otherwise
        gains = make_gains(
            self.view("Kp"),
            self.view("Kd"),
            self.value("q_lyapunov"),
            self.value("rbf_pose_scale"),
            self.value("rbf_rate_scale"),
            self._widths(),
            self.value("gamma"),
            self.value("sigma_emod"),
            self.value("torque_limit_N_m"),
            mode,
            handling,
            self.value("tension_min_N"),
            self.value("tension_max_N"),
            bool(self.value("compensate_gravity")),
            self.value("q_rate_weight"),
            self.value("motor_damping_N_m_s_per_rad"),
            self.value("rbf_inputs"),
            self.value("gamma_composite"),
            self.value("composite_filter_rate_per_s"),
        )
        if not np.all(np.linalg.eigvalsh(gains.P) > 0):
            raise FmiCallError(
                "fmi2ExitInitializationMode: Kp and Kd must make the error dynamics stable "
                f"(P of the Lyapunov equation is not positive definite for Kp = "
                f"{self.view('Kp').tolist()}, Kd = {self.view('Kd').tolist()})"
            )
        return gains, build_model(geometry, params)

    def _widths(self) -> np.ndarray:
        """The Gaussian widths in the units of the RBF inputs (wdpr.controller)."""
        if self.value("rbf_inputs") == "normalised":
            return np.full(N_NODES, self.value("rbf_normalised_width"))
        return np.array(self.view("rbf_width"), dtype=np.float64)

    def step(self, t: float, h: float) -> None:
        if self._control is None:  # the compiled step serves doStep; the C layer came here anyway
            self._control = self._python_entry()
        self._finish(
            t,
            *self._control(
                *self._inputs, self.xi, self.memory, self.gains, self.model, h, *self._results
            ),
        )

    def finish_step(self, t: float, h: float) -> None:
        saturated, feasible, margin, weight_norm, finite = self._last
        self._finish(
            t, bool(saturated), bool(feasible), float(margin), float(weight_norm), bool(finite)
        )

    def _finish(
        self,
        t: float,
        saturated: bool,
        feasible: bool,
        margin: float,
        weight_norm: float,
        finite: bool,
    ) -> None:
        """The law's results: outputs, counters, and the messages they call for."""
        if not finite:
            raise FmiCallError(
                f"fmi2DoStep: the control law gave non-finite torques at t = {t:.6f} s "
                f"(pose error {self.view('e').tolist()})"
            )
        for (store, i), value in zip(
            self._scalar_outputs, (weight_norm, margin, feasible, saturated), strict=True
        ):
            store[i] = value
        saturations, infeasible = self._counters
        if saturated and not saturations:
            self.warn(
                f"t = {t:.6f} s: torque limit {self.value('torque_limit_N_m')} N.m reached "
                f"(further saturations are counted, not logged)"
            )
        self._counters[0] += int(saturated)
        if not feasible and not infeasible:
            self.warn(
                f"t = {t:.6f} s: no tensions within [{self.value('tension_min_N')}, "
                f"{self.value('tension_max_N')}] N give the commanded wrench (margin {margin:.3f} N); "
                f"the max-margin tensions are used until a feasible step"
            )
        elif feasible and infeasible:
            self.warn(f"t = {t:.6f} s: commanded tensions feasible again")
        self._counters[1] = float(not feasible)

    def model_state(self) -> dict[str, np.ndarray]:
        if not hasattr(self, "xi"):
            return {}
        return {"xi": self.xi, "memory": self.memory, "counters": self._counters.copy()}

    def load_model_state(self, arrays: dict[str, np.ndarray]) -> None:
        if "xi" not in arrays:
            self.__dict__.pop("xi", None)
            return
        self.gains, self.model = self._build()
        self.xi = arrays["xi"].reshape(N_NODES, 6).copy()
        self.memory = arrays["memory"].reshape(MEMORY_SIZE).astype(np.float64).copy()
        self._counters = arrays["counters"].astype(np.float64).copy()
        self._bind()
