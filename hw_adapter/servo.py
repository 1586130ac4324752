"""The simulated controller's servo core: 8 motors in torque mode driving the wdpr plant.

Advanced in whole servo cycles of simulated time (I10 / 8,388,608 ms each; 3,713,707 ->
0.4427 ms), never by the wall clock. Per cycle: each motor's DAC word (16-bit, clamped at
+/-Ixx69) becomes a torque through the amplifier gain (10 V full scale), the plant (elastic
wires, wdpr) advances one cycle, and each encoder reads the motor angle as an integer count
(24-bit resolution, extended past one turn). Deterministic: the same commands give the same counts.

Motors start killed with their holding brakes on (a killed motor holds its angle: the brake
carries the wire tension), so the platform hangs at its static equilibrium until torque is
commanded. Modes: killed, open loop (``#nO{c}``: DAC = c % of Ixx69) and closed loop (``#nJ/``,
jogs; the PID of the Turbo PMAC User Manual). A following error beyond Ixx11/16 counts, or an
amplifier fault, kills the motor and sets its status bit. M0 reads the servo cycle counter (24
bits), as the Turbo PMAC's suggested M-variable definitions have it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hw_adapter.commands import PmacCommandError, PmacErrorCode
from wdpr.equilibrium import static_equilibrium
from wdpr.geometry import load_geometry
from wdpr.model import build_model
from wdpr.params import load_physical_params
from wdpr.plant import Plant
from wdpr.trajectories import NOMINAL_POSE

I10_UNITS_PER_MS = 8_388_608
DAC_FULL_SCALE = 32767
DAC_FULL_SCALE_V = 10.0
ENCODER_COUNTS_PER_REV = 2**24
FIRMWARE_VERSION = "1.947"
MAX_FEEDRATE_PERCENT = 8388607  # the largest 24-bit value: the override's register
DEFAULT_CID = 602413  # Turbo PMAC2 (the IMAC-HX's own code is unverified)
N_MOTORS = 8
MOTOR_VARIABLE_DEFAULTS = {
    0: 1,
    8: 96,
    9: 96,
    11: 32000 * 16,
    12: 16000 * 16,
    22: 32.0,
    24: 0,
    28: 160,
    30: 1000.0,
    31: 0.0,
    32: 0.0,
    33: 0.0,
    35: 0.0,
    57: 0,
    58: 0,
    69: 20480,
}
GLOBAL_VARIABLE_DEFAULTS = {3: 1, 6: 3, 10: 3713707, 20: 0x78400, 21: 0, 22: 0, 23: 0}
HEX_VARIABLES = {20, 21, 22, 23}
# M0: the servo cycle counter (defined by default here; on a real card, M0->X:$0,24)
SERVO_COUNTER_M = 0


@dataclass
class Motor:
    mode: str = "killed"  # killed | open | closed
    dac: int = 0
    commanded_counts: float = 0.0
    jog_target: float | None = None
    jog_direction: int = 0
    integrator: float = 0.0
    amp_fault: bool = False
    fatal_following_error: bool = False
    home_complete: bool = False
    home_offset_counts: float = 0.0


class ServoCore:
    n_motors = N_MOTORS

    def __init__(
        self,
        geometry: str = "feasible",
        amp_gain_N_m_per_V: float = 0.127,
        cid: int = DEFAULT_CID,
        pose: np.ndarray = NOMINAL_POSE,
    ) -> None:
        params = load_physical_params()
        self.model = build_model(load_geometry(geometry), params)
        eq = static_equilibrium(
            self.model,
            np.asarray(pose, dtype=float),
            False,
            params.wire.tension_min_N,
            params.wire.tension_max_N,
        )
        self.plant = Plant(
            self.model, eq.y0, eq.rest0_m, False, params.integration.elastic_substep_s
        )
        self.amp_gain = float(amp_gain_N_m_per_V)
        self.cid = int(cid)
        self.cycles = 0
        self.motors = [Motor() for _ in range(N_MOTORS)]
        self.ivars: dict[int, float] = dict(GLOBAL_VARIABLE_DEFAULTS)
        for n in range(1, N_MOTORS + 1):
            self.ivars.update({100 * n + k: v for k, v in MOTOR_VARIABLE_DEFAULTS.items()})
        self.pvars: dict[str, dict[int, float]] = {"P": {}, "Q": {}, "M": {}}
        self._feedrates: dict[int, float] = {}  # coordinate system -> % (100 when not set)
        self._held = self.plant.y[12 : 12 + N_MOTORS].copy()
        self._counts = self._read_encoders()
        self._last_counts = self._counts.copy()
        self._tau = np.zeros(N_MOTORS)

    # ---- time ---------------------------------------------------------------------------
    @property
    def servo_period_s(self) -> float:
        return self.ivars[10] / I10_UNITS_PER_MS * 1e-3

    @property
    def time_s(self) -> float:
        return self.cycles * self.servo_period_s

    def advance(self, cycles: int = 1) -> None:
        for _ in range(int(cycles)):
            self._servo_cycle()

    def _servo_cycle(self) -> None:
        h = self.servo_period_s
        counts_per_ms = h * 1e3
        for i, m in enumerate(self.motors):
            if m.mode == "closed":
                self._pid(i, m, counts_per_ms)
        torque = np.array([self._dac_torque(i) for i in range(N_MOTORS)])
        braked = [m.mode == "killed" for m in self.motors]
        mu = self.model.mu_m_per_rad
        for i in range(N_MOTORS):
            if braked[i]:
                torque[i] = mu * self.plant.tension_N[i]  # the brake carries the wire's pull
        self._tau[:] = torque
        self.plant.step(h, torque, np.zeros(6))
        for i in range(N_MOTORS):
            if braked[i]:
                self.plant.y[12 + i] = self._held[i]
                self.plant.y[12 + N_MOTORS + i] = 0.0
            else:
                self._held[i] = self.plant.y[12 + i]
        self.cycles += 1
        self._last_counts = self._counts
        self._counts = self._read_encoders()
        for i, m in enumerate(self.motors):
            if (
                m.mode == "closed"
                and abs(m.commanded_counts - self.position_counts(i)) > self.ivar(i, 11) / 16.0
            ):
                m.fatal_following_error = True
                self._kill(i)

    def _read_encoders(self) -> np.ndarray:
        angles = self.plant.y[12 : 12 + N_MOTORS]
        return np.floor(angles * ENCODER_COUNTS_PER_REV / (2 * math.pi) + 0.5)

    def _dac_torque(self, i: int) -> float:
        return self.motors[i].dac / DAC_FULL_SCALE * DAC_FULL_SCALE_V * self.amp_gain

    def _pid(self, i: int, m: Motor, counts_per_ms: float) -> None:
        if m.jog_direction:
            m.commanded_counts += m.jog_direction * self.ivar(i, 22) * counts_per_ms
        elif m.jog_target is not None:
            step = self.ivar(i, 22) * counts_per_ms
            delta = m.jog_target - m.commanded_counts
            m.commanded_counts = (
                m.jog_target
                if abs(delta) <= step
                else m.commanded_counts + math.copysign(step, delta)
            )
        scale = self.ivar(i, 8) * 32
        fe = (m.commanded_counts - self.position_counts(i)) * scale
        m.integrator += self.ivar(i, 33) * fe * 2.0**-23
        velocity = (self._counts[i] - self._last_counts[i]) * scale
        out = (
            self.ivar(i, 30) * 2.0**-16 * (fe - self.ivar(i, 31) * velocity / 128.0 + m.integrator)
        )
        self._set_dac(i, out)

    def _set_dac(self, i: int, value: float) -> None:
        limit = int(self.ivar(i, 69))
        self.motors[i].dac = int(max(-limit, min(limit, round(value))))

    # ---- faults the tests and scenarios inject -------------------------------------------
    def inject_amplifier_fault(self, motor: int) -> None:
        self.motors[motor - 1].amp_fault = True
        self._kill(motor - 1)

    def inject_encoder_glitch(self, motor: int, counts: int) -> None:
        self.motors[motor - 1].home_offset_counts -= counts

    def inject_following_error(self, motor: int) -> None:
        """Trip the motor as the servo loop does when |FE| exceeds Ixx11: killed, bit set."""
        self.motors[motor - 1].fatal_following_error = True
        self._kill(motor - 1)

    # ---- what the parser asks (commands.Device) ------------------------------------------
    def ivar(self, i: int, offset: int) -> float:
        return self.ivars[100 * (i + 1) + offset]

    def position_counts(self, i: int) -> float:
        return float(self._counts[i]) - self.motors[i].home_offset_counts

    def get_variable(self, kind: str, number: int) -> str:
        if kind == "I":
            value = self.ivars.get(number, 0)
            return f"${int(value):X}" if number in HEX_VARIABLES else _fmt(value)
        if kind == "M":
            # the Turbo PMAC's suggested M0->X:$0,24: servo cycles, 24 bits
            if number == SERVO_COUNTER_M:
                return str(self.cycles % 2**24)
            motor, offset = divmod(number, 100)
            if 1 <= motor <= N_MOTORS and offset in (61, 62, 66, 68):
                i = motor - 1
                scale = self.ivar(i, 8) * 32
                value = {
                    61: self.motors[i].commanded_counts * scale,
                    62: self.position_counts(i) * scale,
                    66: (self._counts[i] - self._last_counts[i]) * self.ivar(i, 9) * 32,
                    68: self.motors[i].dac,
                }[offset]
                return _fmt(value)
        return _fmt(self.pvars[kind].get(number, 0))

    def set_variable(self, kind: str, number: int, value: float) -> None:
        if kind == "I":
            if number == 10 and not value > 0:
                raise PmacCommandError(
                    PmacErrorCode.ILLEGAL_PARAMETER, f"I10 = {value} (servo period must be > 0)"
                )
            if (
                number % 100 == 69
                and 100 <= number < 100 * (N_MOTORS + 1)
                and not 0 <= value <= DAC_FULL_SCALE
            ):
                raise PmacCommandError(
                    PmacErrorCode.ILLEGAL_PARAMETER, f"I{number} = {value} (0..{DAC_FULL_SCALE})"
                )
            self.ivars[number] = value
        else:
            self.pvars[kind][number] = value

    def _check_motor(self, i: int) -> Motor:
        if not self.ivar(i, 0):
            raise PmacCommandError(
                PmacErrorCode.MOTOR_NOT_ACTIVATED,
                f"motor #{i + 1} is not activated (I{100 * (i + 1)}=0)",
            )
        return self.motors[i]

    def open_loop(self, motor: int, percent: float) -> None:
        i = motor - 1
        m = self._check_motor(i)
        if m.amp_fault or m.fatal_following_error:
            return  # a tripped motor stays off until the fault is cleared (J/ or $$$)
        m.mode = "open"
        self._set_dac(i, max(-100.0, min(100.0, percent)) / 100.0 * self.ivar(i, 69))

    def _kill(self, i: int) -> None:
        m = self.motors[i]
        m.mode, m.dac, m.jog_direction, m.jog_target = "killed", 0, 0, None
        self._held[i] = self.plant.y[12 + i]

    def kill(self, motor: int) -> None:
        self._kill(motor - 1)

    def kill_all(self) -> None:
        for i in range(N_MOTORS):
            self._kill(i)

    def close_loop(self, motor: int) -> None:
        i = motor - 1
        m = self._check_motor(i)
        m.mode, m.commanded_counts, m.integrator, m.fatal_following_error = (
            "closed",
            self.position_counts(i),
            0.0,
            False,
        )
        m.jog_direction, m.jog_target = 0, None

    def jog(self, motor: int, kind: str, target_counts: float | None) -> None:
        i = motor - 1
        m = self._check_motor(i)
        if m.mode != "closed":
            self.close_loop(motor)
        if kind in "+-":
            m.jog_direction, m.jog_target = (1 if kind == "+" else -1), None
        else:
            m.jog_direction, m.jog_target = (
                0,
                (m.commanded_counts if target_counts is None else target_counts),
            )

    def home(self, motor: int) -> None:
        i = motor - 1
        m = self._check_motor(i)
        m.home_offset_counts += self.position_counts(i)
        m.commanded_counts = 0.0
        m.home_complete = True

    def report(self, motor: int, what: str) -> str:
        i = motor - 1
        if what == "P":
            return _fmt(round(self.position_counts(i) * 32) / 32)
        if what == "V":
            return _fmt(float(self._counts[i] - self._last_counts[i]))
        m = self.motors[i]
        return _fmt(m.commanded_counts - self.position_counts(i) if m.mode == "closed" else 0.0)

    def motor_status(self, motor: int) -> str:
        i = motor - 1
        m = self.motors[i]
        word1 = (
            (bool(self.ivar(i, 0)) << 23)
            | ((m.mode != "killed") << 19)
            | ((m.mode != "closed") << 18)
            | ((m.jog_direction == 0) << 13)
        )
        fe = abs(m.commanded_counts - self.position_counts(i)) if m.mode == "closed" else 0.0
        word2 = (
            (m.home_complete << 10)
            | (m.amp_fault << 3)
            | (m.fatal_following_error << 2)
            | ((fe > self.ivar(i, 12) / 16.0) << 1)
            | ((m.mode == "closed" and fe <= self.ivar(i, 28) / 16.0) << 0)
        )
        return f"{word1:06X}{word2:06X}"

    def cs_status(self, cs: int) -> str:
        return "0" * 18

    def global_status(self) -> str:
        return "0" * 12

    def feedrate(self, cs: int) -> str:
        """``%``: the coordinate system's feed-rate override, in percent (100 at power-on)."""
        return _fmt(self._feedrates.get(cs, 100.0))

    def set_feedrate(self, cs: int, percent: float) -> None:
        """``%n``: the override of coordinate system ``cs`` (0..8388607 %, as the Turbo PMAC
        takes; the simulator runs no motion programs, so it only keeps the value)."""
        if not 0.0 <= percent <= MAX_FEEDRATE_PERCENT:
            raise PmacCommandError(
                PmacErrorCode.ILLEGAL_PARAMETER,
                f"feed-rate override {percent:g} % (0..{MAX_FEEDRATE_PERCENT} %)",
            )
        self._feedrates[cs] = percent

    def identity(self, what: str) -> str:
        return FIRMWARE_VERSION if what == "VER" else str(self.cid)

    def reset(self) -> None:
        """$$$: kill everything, clear faults, restore default variables (the plant keeps its state)."""
        self.kill_all()
        for m in self.motors:
            m.amp_fault = m.fatal_following_error = False
        self.ivars.update(GLOBAL_VARIABLE_DEFAULTS)
        for n in range(1, N_MOTORS + 1):
            self.ivars.update({100 * n + k: v for k, v in MOTOR_VARIABLE_DEFAULTS.items()})
        self._feedrates.clear()

    @property
    def applied_torque_N_m(self) -> np.ndarray:
        return self._tau.copy()


def _fmt(value: float) -> str:
    """PMAC-style numbers: integers without a point, others with up to 6 decimals."""
    v = float(value)
    if v.is_integer():
        return str(int(v))
    return f"{v:.6f}".rstrip("0").rstrip(".")
