"""The plant as an object: state, one communication step, outputs, and the whole state as data.

This is what the plant FMU and the simulated PMAC servo core both wrap. All physics is in the
kernels it calls; this class only keeps the arrays and the clock.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from wdpr.attitude import omega_to_rate, rotation_into
from wdpr.integrate import integrate_window, rhs
from wdpr.jit import kernel, specialized
from wdpr.kinematics import wire_geometry, wire_length_rate
from wdpr.model import PlantModel


@kernel
def plant_outputs(
    y: np.ndarray, rest0: np.ndarray, model: PlantModel, rigid: bool, T: np.ndarray, out: np.ndarray
) -> None:
    """Fill ``out`` = [X (6), X' (6), theta (m), theta' (m), T (m), L (m)] from the state.

    Rigid wires: theta = (L0 - L) / mu and theta' = -L' / mu, wire by wire."""
    m = rest0.shape[0]
    mu = model.mu_m_per_rad
    R = np.empty((3, 3))
    rotation_into(y[3], y[4], y[5], R)
    out[:6] = y[:6]
    out[6:9] = y[6:9]
    omega_to_rate(y[4], y[5], y[9:12], out[9:12])
    for i in range(m):
        rx, ry, rz, ux, uy, uz, L = wire_geometry(
            model.frame_points_m, model.platform_points_m, R, y, i
        )
        if rigid:
            out[12 + i] = (rest0[i] - L) / mu
            out[12 + m + i] = -wire_length_rate(rx, ry, rz, ux, uy, uz, y[6:12]) / mu
        out[12 + 3 * m + i] = L
    if not rigid:
        out[12 : 12 + 2 * m] = y[12 : 12 + 2 * m]
    out[12 + 2 * m : 12 + 3 * m] = T


@kernel
def slack_bits(T: np.ndarray, rigid: bool) -> int:
    """Bit i set when wire i is slack (elastic: T_i <= 0) or pushes (rigid: T_i < 0)."""
    bits = 0
    for i in range(T.shape[0]):
        if T[i] < 0.0 or (not rigid and T[i] == 0.0):
            bits |= 1 << i
    return bits


@kernel
def step_with_outputs(
    y: np.ndarray,
    tau: np.ndarray,
    w_ext: np.ndarray,
    model: PlantModel,
    rest0: np.ndarray,
    rigid: bool,
    dt: float,
    max_substep: float,
    T: np.ndarray,
    out: np.ndarray,
) -> int:
    """integrate_window, then plant_outputs into ``out``: one call from Python instead of two
    (each call unpacks the model again, about 1.5 us). Returns :func:`slack_bits` at the end of
    the step, or -1 when the state or the tensions are no longer finite."""
    integrate_window(y, tau, w_ext, model, rest0, rigid, dt, max_substep, T)
    plant_outputs(y, rest0, model, rigid, T, out)
    for j in range(y.shape[0]):
        if not np.isfinite(y[j]):
            return -1
    for i in range(T.shape[0]):
        if not np.isfinite(T[i]):
            return -1
    return slack_bits(T, rigid)


STATE_HEADER = 2  # [time_s, rigid flag] in front of the flat state vector


class Plant:
    """A WDPR plant with rigid or elastic wires, advanced in communication steps."""

    def __init__(
        self,
        model: PlantModel,
        y0: np.ndarray,
        rest0_m: np.ndarray,
        rigid: bool,
        max_substep_s: float,
    ) -> None:
        self.model = model
        self.rigid = bool(rigid)
        self.max_substep_s = float(max_substep_s)
        self.n_wires = model.frame_points_m.shape[0]
        self.y = np.array(y0, dtype=np.float64)
        self.rest0_m = np.array(rest0_m, dtype=np.float64)
        self.clock_s = np.zeros(1)  # [time, s]: an array, so that compiled callers advance it too
        self.tension_N = np.zeros(self.n_wires)
        self._tau = np.zeros(self.n_wires)
        self._w_ext = np.zeros(6)
        self._dy = np.zeros_like(self.y)
        # the hot calls, bound to this plant's arrays (which it keeps for its whole life)
        self._integrate = specialized(
            integrate_window,
            self.y,
            self._tau,
            self._w_ext,
            model,
            self.rest0_m,
            self.rigid,
            1e-3,
            self.max_substep_s,
            self.tension_N,
        )
        self._step_and_write: Callable[..., int] | None = None  # made by bind_outputs
        self._outputs: np.ndarray | None = None
        self.refresh_tensions()

    def refresh_tensions(self) -> None:
        """Tensions at the present state and inputs (a step leaves them up to date too)."""
        rhs(
            self.y,
            self._tau,
            self._w_ext,
            self.model,
            self.rest0_m,
            self.rigid,
            self._dy,
            self.tension_N,
            np.zeros(6),
            np.zeros((3, 3)),
        )

    def held_inputs(self) -> tuple[np.ndarray, np.ndarray]:
        """The arrays the next step reads its torques (m,) and wrench (6,) from (the plant keeps
        them for its whole life; write into them in place)."""
        return self._tau, self._w_ext

    def set_inputs(self, tau_N_m: np.ndarray, w_ext: np.ndarray) -> None:
        """Hold these torques and wrench; tensions are refreshed (for the rigid model they depend on tau)."""
        self._tau[:] = tau_N_m
        self._w_ext[:] = w_ext
        self.refresh_tensions()

    def step(self, dt_s: float, tau_N_m: np.ndarray, w_ext: np.ndarray) -> None:
        """Advance by dt_s with torques and external wrench held constant."""
        self._tau[:] = tau_N_m
        self._w_ext[:] = w_ext
        self._integrate(
            self.y,
            self._tau,
            self._w_ext,
            self.model,
            self.rest0_m,
            self.rigid,
            dt_s,
            self.max_substep_s,
            self.tension_N,
        )
        self.clock_s[0] += dt_s

    def step_and_write(
        self, dt_s: float, tau_N_m: np.ndarray, w_ext: np.ndarray, outputs: np.ndarray
    ) -> int:
        """:meth:`step`, then :meth:`write_outputs` into ``outputs``, in one kernel call. Returns
        :meth:`slack_bits`, or -1 when the state or the tensions are no longer finite."""
        if outputs is not self._outputs:
            self.bind_outputs(outputs)
        self._tau[:] = tau_N_m
        self._w_ext[:] = w_ext
        step_and_write = self._step_and_write
        assert step_and_write is not None  # bind_outputs made it
        n = step_and_write(
            self.y,
            self._tau,
            self._w_ext,
            self.model,
            self.rest0_m,
            self.rigid,
            dt_s,
            self.max_substep_s,
            self.tension_N,
            outputs,
        )
        self.clock_s[0] += dt_s
        return n

    def bind_outputs(self, outputs: np.ndarray) -> None:
        """Compile (or load) :meth:`step_and_write` for this ``outputs`` array now, not in the
        first step (18 ms from numba's cache). A later call with another array binds again."""
        size = 12 + 4 * self.n_wires
        if not (
            isinstance(outputs, np.ndarray)
            and outputs.dtype == np.float64
            and outputs.shape == (size,)
            and outputs.flags.c_contiguous
            and outputs.flags.writeable
        ):
            raise ValueError(
                f"plant outputs must be a writeable contiguous float64 array of shape ({size},), "
                f"got {type(outputs).__name__} {getattr(outputs, 'dtype', '')} {getattr(outputs, 'shape', '')}"
            )
        self._step_and_write = specialized(
            step_with_outputs,
            self.y,
            self._tau,
            self._w_ext,
            self.model,
            self.rest0_m,
            self.rigid,
            1e-3,
            self.max_substep_s,
            self.tension_N,
            outputs,
        )
        self._outputs = outputs

    @property
    def time_s(self) -> float:
        return float(self.clock_s[0])

    # outputs -------------------------------------------------------------------------------
    @property
    def pose(self) -> np.ndarray:
        return self.y[:6].copy()

    def slack_bits(self) -> int:
        """Bit i set when wire i is slack (elastic: zero tension) or pushes (rigid: negative tension)."""
        return slack_bits(self.tension_N, self.rigid)

    def n_slack_or_negative(self) -> int:
        return self.slack_bits().bit_count()

    def write_outputs(self, out: np.ndarray) -> None:
        """All outputs in one call, in the order of :func:`plant_outputs`."""
        plant_outputs(self.y, self.rest0_m, self.model, self.rigid, self.tension_N, out)

    # the whole state ----------------------------------------------------------------------
    def get_state(self) -> np.ndarray:
        """Everything that determines the future: clock, model kind, state, rest lengths, inputs."""
        return np.concatenate(
            (
                [self.time_s, float(self.rigid)],
                self.y,
                self.rest0_m,
                self.tension_N,
                self._tau,
                self._w_ext,
            )
        )

    def set_state(self, state: np.ndarray) -> None:
        state = np.asarray(state, dtype=np.float64)
        expected = STATE_HEADER + self.y.size + 3 * self.n_wires + 6
        if state.shape != (expected,) or bool(state[1]) != self.rigid:
            raise ValueError(
                f"state of shape {state.shape} (rigid={bool(state[1]) if state.size > 1 else '?'}) "
                f"does not fit this plant: expected ({expected},), rigid={self.rigid}"
            )
        self.clock_s[0] = state[0]
        parts = np.split(
            state[STATE_HEADER:], np.cumsum([self.y.size, self.n_wires, self.n_wires, self.n_wires])
        )
        self.y[:], self.rest0_m[:], self.tension_N[:], self._tau[:], self._w_ext[:] = parts
