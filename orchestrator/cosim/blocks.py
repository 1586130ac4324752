"""Signal blocks: the trajectory (eq. 36, prototype 1-DOF) and the disturbance (eq. 34-35).

Each is a ``component_api.component.Component``: a block's outputs after ``advance(t, h)`` are
its values at t (a sampled, memory-less block). Each also offers its step as a C function to
the master's compiled loop: the one its FMU's C layer calls (trajectory_fmu.native_step,
disturbance_fmu.native_step), so a scenario and its SSP export step through the same code.
"""

from __future__ import annotations

from typing import Any, NoReturn

import numpy as np

from component_api.component import Component, NativeStep, port_names
from component_api.errors import CosimError, ScenarioError, option_number
from fmu_runtime.native import ArgumentTable, native_steps_enabled
from wdpr.disturbance import PAPER_COEFFICIENTS, disturbance_into
from wdpr.errors import WdprError
from wdpr.jit import specialized
from wdpr.params import load_physical_params
from wdpr.trajectories import trajectory_by_name

AXES = 6


class Block(Component):
    kind = "block"

    def __init__(self, name: str, inputs: list[str], outputs: list[str]) -> None:
        self.name, self.inputs, self.outputs = name, inputs, outputs
        self.in_values = np.zeros(len(inputs))
        self.out_values = np.zeros(len(outputs))

    def initialize(self, start_time_s: float) -> None:
        self.advance(start_time_s, 0.0)

    def native_step(self) -> NativeStep | None:
        if not native_steps_enabled():
            return None
        address, table = self._kernel_step()
        return NativeStep(NativeStep.KERNEL, address, table.address, table, self._failed)

    def _kernel_step(self) -> tuple[int, ArgumentTable]:
        """(the address of the block's step as a C function, its argument table)."""
        raise NotImplementedError

    def _failed(self, t: float, status: int, detail: int) -> NoReturn:
        raise CosimError(self.name, "its compiled step", t, f"the kernel returned {status}")


class TrajectoryBlock(Block):
    """Outputs Xd, dXd, ddXd (m, rad and their rates) of a named trajectory at t."""

    kind = "trajectory"
    OPTIONS = frozenset({"trajectory", "amplitudes"})

    def __init__(self, name: str, options: dict[str, Any]) -> None:
        super().__init__(name, [], port_names("Xd") + port_names("dXd") + port_names("ddXd"))
        try:
            self.trajectory = trajectory_by_name(
                str(options.get("trajectory", "paper-6dof")), **dict(options.get("amplitudes", {}))
            )
        except (WdprError, TypeError) as exc:
            raise ScenarioError([f"components.{name}: {exc}"]) from exc
        self._sample = self.trajectory.sampler(self.out_values)

    def advance(self, t: float, h: float) -> None:
        self._sample(t)

    def _kernel_step(self) -> tuple[int, ArgumentTable]:
        from trajectory_fmu.native_step import sine_plan

        return sine_plan(self.trajectory, self.out_values)


def disturbance_scales(name: str, options: dict[str, Any]) -> np.ndarray:
    """The per-axis scales of eq. (34): ``scale`` (all axes) times ``force_scale`` (x, y, z) and
    ``moment_scale`` (roll, pitch, yaw), or ``axis_scales`` (6 numbers) instead of the last two.
    1 everywhere is eq. (34) literally, in N and N.m."""
    scale = option_number(name, "scale", options.get("scale", 1.0))
    if "axis_scales" in options:
        if "force_scale" in options or "moment_scale" in options:
            raise ScenarioError(
                [
                    f"components.{name}.axis_scales: give either axis_scales or force_scale / moment_scale"
                ]
            )
        axis = options["axis_scales"]
        if not isinstance(axis, (list, tuple)) or len(axis) != AXES:
            raise ScenarioError(
                [
                    f"components.{name}.axis_scales = {axis!r} must be 6 numbers (x, y, z, roll, pitch, yaw)"
                ]
            )
        per_axis = [option_number(name, f"axis_scales[{k + 1}]", a) for k, a in enumerate(axis)]
    else:
        per_axis = [option_number(name, "force_scale", options.get("force_scale", 1.0))] * 3 + [
            option_number(name, "moment_scale", options.get("moment_scale", 1.0))
        ] * 3
    return scale * np.array(per_axis, dtype=np.float64)


class DisturbanceBlock(Block):
    """Eq. (34)-(35): w = s_k (d1 + d2 |e| + d3 |e'|) on axis k (N, N.m), from X - Xd at t, s_k the
    per-axis scales (:func:`disturbance_scales`)."""

    kind = "disturbance"
    OPTIONS = frozenset(
        {
            "coefficients",
            "include_weight",
            "mass_kg",
            "gravity_m_per_s2",
            "scale",
            "force_scale",
            "moment_scale",
            "axis_scales",
        }
    )

    def __init__(self, name: str, options: dict[str, Any]) -> None:
        super().__init__(
            name,
            port_names("Xd") + port_names("dXd") + port_names("X") + port_names("dX"),
            port_names("w"),
        )
        params = load_physical_params()
        coefficients = options.get("coefficients", PAPER_COEFFICIENTS)
        if not isinstance(coefficients, (list, tuple)) or len(coefficients) != 3:
            raise ScenarioError(
                [f"components.{name}.coefficients = {coefficients!r} must be 3 numbers (eq. 34)"]
            )
        self.coefficients = tuple(option_number(name, "coefficients", c) for c in coefficients)
        self.include_weight = bool(options.get("include_weight", False))
        self.mass_kg = option_number(
            name, "mass_kg", options.get("mass_kg", params.end_effector.mass_kg)
        )
        self.gravity = option_number(
            name,
            "gravity_m_per_s2",
            options.get("gravity_m_per_s2", params.environment.gravity_m_per_s2),
        )
        if self.mass_kg < 0:
            raise ScenarioError(
                [f"components.{name}.mass_kg = {self.mass_kg!r} must be a finite number of kg >= 0"]
            )
        self.scales = disturbance_scales(name, options)
        v = self.in_values
        weight_N = self.mass_kg * self.gravity if self.include_weight else 0.0
        self._args = (
            v[:6],
            v[6:12],
            v[12:18],
            v[18:24],
            *self.coefficients,
            weight_N,
            self.scales,
            self.out_values,
        )
        self._evaluate = specialized(disturbance_into, *self._args)

    def advance(self, t: float, h: float) -> None:
        self._evaluate(*self._args)

    def _kernel_step(self) -> tuple[int, ArgumentTable]:
        from disturbance_fmu.native_step import disturbance_plan

        return disturbance_plan(*self._args)
