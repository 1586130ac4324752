"""The hardware adapter: an orchestrator component with the plant FMU's ports that drives a
(simulated) Turbo PMAC over its Ethernet protocol instead of an FMU.

Per control tick: one line (under 255 characters) carries the torques as open-loop commands
(``#1O<c1>..#8O<c8>``) as soon as the controller has them; time advances to the tick's end
(lock-step: the side channel; real-time: the wall clock); one query line reads every encoder,
every status word and the servo counter (``#1P..#8P#1V..#8V#1?..#8?M0``). In lock-step the
torques act from the instant they were measured for, unless ``command_delay_cycles`` delays them
by whole servo cycles: how lock-step reproduces the measurement-to-actuation latency of a
real-time loop. The pose comes from the measured wire lengths by the core's forward kinematics,
L_i = L_i(X_home) - mu (theta_i - theta_home,i) (wire stretch is not measured, as on the
prototype), so the controller cannot tell which plant it drives. Tensions are not measured: T
and n_slack read 0.

Like a careful lab program it checks every tick: each motor's status word (amplifier fault,
fatal following error, a motor that is no longer in open loop), encoder jumps no motor can make
in the servo cycles that passed (beyond MAX_MOTOR_SPEED_RAD_PER_S), wire lengths that fit no
pose, a lost connection and replies slower than ``max_reply_s`` (by default the mode's
MAX_REPLY_S, hw_adapter/adapter_options.py). Any of them raises CosimError, the master stops,
and terminate() kills every motor (Ctrl-K, over a new connection if the old one was lost) and
reads every status word back before the simulator is stopped; the log's metadata says whether every amplifier was off
(``motors``), and the log stays complete. Faults listed in the scenario (``faults = [{ kind =
"amplifier", motor = 3, at_s = 0.05 }, ...]``; kinds amplifier, encoder_glitch (counts),
following_error, slow (ms), drop) are injected through the simulator's side channel when their
time comes.

Real time (``mode = "realtime"``): ``servo_clock`` ("auto", "spin", "sleep") is the simulator's
clock. "auto" spins when two or more cores are allowed; the simulator then runs on the last one
and the master on the others until terminate(), and run.py keeps the log writer off it.
``rt_priority = N`` runs the simulator's servo loop at SCHED_FIFO priority N and the master's
thread (the tick loop) at N - 1 from initialize() to terminate(), as a lab PC runs them
(hw_adapter/realtime_priority.py: what that needs of the machine). ``tick_clock`` is how the
tick loop waits for a tick's end: "sleep-spin" (default; sleep, then spin the last 250 us) or
"spin" (the whole wait, so its core never goes idle; see hw_adapter/clock.py).
"""

from __future__ import annotations

import math
import os
import socket
import time

import numpy as np
from dls_pmaclib.dls_pmacremote import PmacEthernetInterface

from component_api.component import Component, port_names
from component_api.errors import CosimError
from hw_adapter.adapter_options import FAULT_COMMANDS, AdapterOptions
from hw_adapter.clock import TICK_CLOCKS, wait_until
from hw_adapter.realtime_priority import (
    RealtimePriorityError,
    Scheduling,
    restore,
    set_fifo,
    throttle_problem,
    tick_loop_priority,
)
from hw_adapter.servo import (
    DAC_FULL_SCALE,
    DAC_FULL_SCALE_V,
    ENCODER_COUNTS_PER_REV,
    I10_UNITS_PER_MS,
)
from hw_adapter.simulator_process import SimulatorProcess, SimulatorStartError, start_simulator
from wdpr.equilibrium import static_equilibrium
from wdpr.forward_kinematics import ForwardKinematicsError, forward_kinematics
from wdpr.geometry import load_geometry
from wdpr.kinematics import pose_jacobian, wire_lengths
from wdpr.model import build_model
from wdpr.params import load_physical_params
from wdpr.trajectories import NOMINAL_POSE

N = 8
MAX_MOTOR_SPEED_RAD_PER_S = 2 * math.pi * 6000 / 60  # SGM7J-04A maximum speed, 6000 rpm
# real-time mode: this many overruns in a row -> the loop cannot keep real time
MAX_LATE_TICKS_IN_A_ROW = 20
# real-time mode: a tick that starts later than this share of a tick is an overrun
OVERRUN_FRACTION = 0.1
AMP_FAULT_BIT, FATAL_FE_BIT, AMP_ENABLED_BIT = 1 << 3, 1 << 2, 1 << 19
COUNT_RAD = 2 * math.pi / ENCODER_COUNTS_PER_REV
STATUS_QUERY = "".join(f"#{i}?" for i in range(1, N + 1))
# positions, speeds, status words, servo counter
QUERY = (
    "".join(f"#{i}P" for i in range(1, N + 1))
    + "".join(f"#{i}V" for i in range(1, N + 1))
    + STATUS_QUERY
    + "M0"
)


class PmacAdapter(Component):
    kind = "pmac"
    geometry: str  # always one: the simulator runs it
    OPTIONS = frozenset(
        {
            "mode",
            "geometry",
            "amp_gain_N_m_per_V",
            "max_reply_s",
            "faults",
            "command_delay_cycles",
            "servo_clock",
            "rt_priority",
            "tick_clock",
        }
    )

    def __init__(self, name: str, options: dict) -> None:
        self.name = name
        self.inputs = port_names("tau", N) + port_names("w_ext", 6)
        self.outputs = (
            port_names("X", 6)
            + port_names("dX", 6)
            + port_names("theta", N)
            + port_names("dtheta", N)
            + port_names("T", N)
            + port_names("L", N)
            + port_names("tau_hold", N)
            + ["n_slack"]
        )
        self.in_values = np.zeros(len(self.inputs))
        self.out_values = np.zeros(len(self.outputs))
        o = AdapterOptions.from_table(name, options)
        self.mode, self.geometry, self.amp_gain = o.mode, o.geometry, o.amp_gain
        self.max_reply_s, self.delay_cycles = o.max_reply_s, o.delay_cycles
        self.servo_clock, self.tick_clock, self.rt_priority = (
            o.servo_clock,
            o.tick_clock,
            o.rt_priority,
        )
        self.faults = o.faults
        self._scheduling_before: Scheduling | None = None
        # real time; a run that never started has none
        self.ticks, self.overruns, self.slip_s, self.worst_late_s = (0, 0, 0.0, 0.0)
        params = load_physical_params()
        self.model = build_model(load_geometry(self.geometry), params)
        eq = static_equilibrium(
            self.model, NOMINAL_POSE, False, params.wire.tension_min_N, params.wire.tension_max_N
        )
        self.tau_hold = eq.tau0_N_m
        self.home_lengths = wire_lengths(
            self.model.frame_points_m, self.model.platform_points_m, NOMINAL_POSE
        )
        # The encoders measure rest lengths; the wires stretch by T L / EA (4 mm at 335 N here), and
        # no pose fits lengths that stretch unequally. So forward kinematics may miss by up to the
        # stretch spread of the allowed tensions before the lengths count as inconsistent (a slack
        # wire, lost counts). (Correcting the lengths by tensions estimated from the commanded
        # torques would close a loop through the measurement with a gain far above 1.)
        wire = params.wire
        self.fk_tolerance_m = (
            (wire.tension_max_N - wire.tension_min_N)
            * float(self.home_lengths.max())
            / wire.axial_stiffness_EA_N
        )
        self._simulator: SimulatorProcess | None = None
        self._side: socket.socket | None = None
        # the simulator's own core in real time (run.py keeps the log off it)
        self.reserved_cpus = set()
        self.time_s = 0.0

    # ---- connection -----------------------------------------------------------------------
    def initialize(self, start_time_s: float) -> None:
        clock = self._servo_clock()
        if self.rt_priority is not None and self.tick_clock == "spin":
            problem = throttle_problem("tick loop", "use tick_clock = 'sleep-spin'")
            if problem:
                raise CosimError(
                    self.name,
                    "tick loop priority",
                    start_time_s,
                    f"rt_priority = {self.rt_priority} with tick_clock = 'spin': {problem}",
                )
        # a spinning servo loop needs a core of its own (see give_it_a_core), until terminate()
        try:
            simulator = start_simulator(
                self.geometry,
                self.mode == "lockstep",
                clock,
                own_core=self.mode == "realtime" and clock == "spin",
                rt_priority=self.rt_priority,
            )
        except SimulatorStartError as exc:
            raise CosimError(self.name, "pmac-sim start", start_time_s, str(exc)) from exc
        self._simulator, self.reserved_cpus = simulator, simulator.own_cpus
        # this thread is the tick loop; the simulator's cycle comes first
        if self.rt_priority is not None:
            try:
                self._scheduling_before = set_fifo(tick_loop_priority(self.rt_priority))
            except RealtimePriorityError as exc:
                raise CosimError(self.name, "tick loop priority", start_time_s, str(exc)) from exc
        port, side = simulator.port, simulator.side_port
        self.pmac = PmacEthernetInterface(timeout=5.0)
        self.pmac.setConnectionParams("127.0.0.1", port)
        error = self._connect()
        if error:
            raise CosimError(self.name, "connect", start_time_s, error)
        self._side = side_socket = socket.create_connection(("127.0.0.1", side), timeout=5.0)
        self._side_file = side_socket.makefile("rwb")
        ivars = self._ask("i10 i169")
        self.servo_period_s = float(ivars[0]) / I10_UNITS_PER_MS * 1e-3
        self.dac_limit = float(ivars[1])
        self._theta_home: np.ndarray | None = None
        self._last_counts: np.ndarray | None = None
        self._last_servo_counter = 0
        self._started = False
        self._late = 0
        self._wall0: float | None = None
        self.ticks, self.overruns, self.slip_s, self.worst_late_s = 0, 0, 0.0, 0.0
        self.time_s = start_time_s
        self._read()

    def _servo_clock(self) -> str:
        """The simulator's real-time clock: "auto" spins when there are two or more cores to run on."""
        if self.servo_clock != "auto":
            return self.servo_clock
        # no core placement here (not Linux): a spinning loop would share
        if not hasattr(os, "sched_getaffinity"):
            return "sleep"
        return "spin" if len(os.sched_getaffinity(0)) >= 2 else "sleep"

    def _connect(self) -> str | None:
        """Connect the client; the error text, or None. (dls-pmaclib leaves the socket of a
        refused connection open.)"""
        error = self.pmac.connect()
        if (
            error
            and not self.pmac.isConnectionOpen
            and getattr(self.pmac, "sock", None) is not None
        ):
            self.pmac.sock.close()
        return error

    def _ask(self, line: str) -> list[str]:
        start = time.perf_counter()
        try:
            reply, ok = self.pmac.sendCommand(line)
        # dls-pmaclib indexes an empty reply when the peer closes
        except (OSError, IndexError, ValueError) as exc:
            reply, ok = f"{type(exc).__name__}: {exc}", False
        elapsed = time.perf_counter() - start
        if not ok:
            raise CosimError(
                self.name,
                f"PMAC command {line[:40]!r}",
                self.time_s,
                f"connection lost or unusable: {reply}",
            )
        if reply.startswith("\x07"):
            raise CosimError(
                self.name,
                f"PMAC command {line[:40]!r}",
                self.time_s,
                f"controller error {reply.strip()!r}",
            )
        if elapsed > self.max_reply_s:
            raise CosimError(
                self.name,
                f"PMAC command {line[:40]!r}",
                self.time_s,
                f"reply took {elapsed * 1e3:.1f} ms (limit max_reply_s = {self.max_reply_s * 1e3:.0f} ms)",
            )
        return reply.split("\r")[:-1]

    def _side_request(self, text: str) -> str:
        self._side_file.write((text + "\n").encode())
        self._side_file.flush()
        answer = self._side_file.readline().decode().strip()
        if not answer.startswith("OK"):
            raise CosimError(
                self.name, f"side channel {text!r}", self.time_s, answer or "no answer"
            )
        return answer

    def _advance_cycles(self, cycles: int) -> None:
        self._side_request(f"ADVANCE {cycles}")

    def _inject_due_faults(self, t: float) -> None:
        while self.faults and self.faults[0].get("at_s", 0.0) <= t + 1e-12:
            fault = self.faults.pop(0)
            self._side_request(
                FAULT_COMMANDS[fault["kind"]].format(
                    motor=fault.get("motor", 1),
                    counts=fault.get("counts", 100000),
                    ms=fault.get("ms", 100),
                )
            )

    # ---- one tick -------------------------------------------------------------------------
    def advance(self, t: float, h: float) -> None:
        self._inject_due_faults(t)
        self._started = True
        commands = self._torque_commands()
        if self.mode == "lockstep":
            cycles = max(1, round(h / self.servo_period_s))
            if self.delay_cycles > cycles:
                raise CosimError(
                    self.name,
                    "lock-step tick",
                    t,
                    f"command_delay_cycles = {self.delay_cycles} is longer "
                    f"than the tick ({cycles} servo cycles); allowed 0..{cycles}",
                )
            if self.delay_cycles:
                self._advance_cycles(self.delay_cycles)
            self._ask(commands)
            if cycles > self.delay_cycles:
                self._advance_cycles(cycles - self.delay_cycles)
        else:
            self._ask(commands)
            self._pace(t, h)
        self.time_s = t + h
        self._read()

    def _pace(self, t: float, h: float) -> None:
        """Real time: wait for the tick's end on the wall clock. A tick that comes later than
        OVERRUN_FRACTION of a tick is an overrun: it runs at once and the schedule restarts from
        it (the lost time is ``slip_s``), as a lab loop skips rather than bunches ticks."""
        self.ticks += 1
        if self._wall0 is None:  # the wall clock starts with the first tick, not at start-up
            self._wall0 = time.perf_counter() - t
        wall0 = self._wall0
        late = time.perf_counter() - (wall0 + t + h)
        if late < 0:
            wait_until(wall0 + t + h, TICK_CLOCKS[self.tick_clock])
        self.worst_late_s = max(self.worst_late_s, late)
        if late <= OVERRUN_FRACTION * h:
            self._late = 0
            return
        self.overruns += 1
        self._late += 1
        self._wall0 = wall0 + late
        self.slip_s += late
        if self._late >= MAX_LATE_TICKS_IN_A_ROW:
            raise CosimError(
                self.name,
                "real-time tick",
                t,
                f"{self._late} overruns in a row (ticks of {h * 1e3:.3f} ms "
                f"starting over {OVERRUN_FRACTION:.0%} of a tick late): this loop cannot keep real time; "
                "use lock-step or a longer step",
            )

    def _kill_all(self) -> str:
        """Ctrl-K, then every motor's status word read back: what the run reports of its motors.
        A lost connection is opened again first, once: stopping the motors is the one duty a lab
        program keeps after any failure."""
        for attempt in range(2):
            try:
                if attempt or not self.pmac.isConnectionOpen:
                    self.pmac.disconnect()
                    error = self._connect()
                    if error:
                        return f"NOT CONFIRMED killed: reconnecting to kill them failed ({error})"
                self.pmac.sendCommand("\x0b")
                reply, ok = self.pmac.sendCommand(STATUS_QUERY)
            # dls-pmaclib indexes an empty reply when the peer closes
            except (OSError, IndexError, ValueError) as exc:
                reply, ok = f"{type(exc).__name__}: {exc}", False
            words = reply.split("\r")[:-1] if ok else []
            if len(words) == N and all(len(w) == 12 for w in words):
                break
        else:
            return f"NOT CONFIRMED killed: no status words after Ctrl-K (reply {reply!r})"
        self.pmac.disconnect()
        on = [i + 1 for i, w in enumerate(words) if status_words(w)[0] & AMP_ENABLED_BIT]
        if on:
            return f"NOT CONFIRMED killed: amplifiers of motors {on} still enabled after Ctrl-K"
        return f"killed: all {N} amplifiers off after Ctrl-K (status words read back)"

    def run_report(self) -> dict[str, str]:
        """How the motors were left, and the timing of the run, for the log's metadata."""
        motors = getattr(
            self, "motors_report", "not stopped by the adapter (terminate did not run)"
        )
        if self.mode == "lockstep":
            return {"mode": "lockstep", "motors": motors}
        scheduling = (
            "default"
            if self.rt_priority is None
            else f"SCHED_FIFO {self.rt_priority} (simulator), {tick_loop_priority(self.rt_priority)} (tick loop)"
        )
        return {
            "mode": "realtime",
            "motors": motors,
            "scheduling": scheduling,
            "ticks": str(self.ticks),
            "overruns": str(self.overruns),
            "overrun_share": f"{self.overruns / max(1, self.ticks):.4%}",
            "slip_s": f"{self.slip_s:.6f}",
            "worst_late_s": f"{self.worst_late_s:.6f}",
        }

    def _torque_commands(self) -> str:
        """``#1O<percent>..#8O<percent>``: the torques, as open-loop DAC output in % of Ixx69."""
        tau = self.in_values[:N]
        percent = tau / (self.amp_gain * DAC_FULL_SCALE_V * self.dac_limit / DAC_FULL_SCALE) * 100.0
        line = "".join(f"#{i + 1}O{p:.4f}" for i, p in enumerate(percent))
        assert len(line) < 255, line  # the common client packs the length in one byte
        return line

    def _read(self) -> None:
        lines = self._ask(QUERY)
        values = [float(v) for v in lines[: 2 * N]]
        counts, per_cycle = np.array(values[:N]), np.array(values[N:])
        self._check_status(lines[2 * N : 3 * N], counts, int(lines[3 * N]))
        theta = counts * COUNT_RAD
        if self._theta_home is None:
            self._theta_home = theta.copy()
        theta_home = self._theta_home
        dtheta = per_cycle * COUNT_RAD / self.servo_period_s
        mu = self.model.mu_m_per_rad
        lengths = self.home_lengths - mu * (theta - theta_home)
        guess = self.out_values[:6] if np.any(self.out_values[:6]) else NOMINAL_POSE
        try:
            pose, _ = forward_kinematics(
                self.model.frame_points_m,
                self.model.platform_points_m,
                lengths,
                guess,
                residual_tol_m=self.fk_tolerance_m,
            )
        except ForwardKinematicsError as exc:
            raise CosimError(
                self.name,
                "forward kinematics",
                self.time_s,
                f"{exc}: the encoders' wire lengths fit no pose (a slack wire, or lost counts)",
            ) from exc
        J = pose_jacobian(self.model.frame_points_m, self.model.platform_points_m, pose)
        dpose = np.linalg.lstsq(J, -mu * dtheta, rcond=None)[0]
        self.out_values[:] = np.concatenate(
            [pose, dpose, theta, dtheta, np.zeros(N), lengths, self.tau_hold, [0.0]]
        )

    def _check_status(self, words: list[str], counts: np.ndarray, servo_counter: int) -> None:
        for i, word in enumerate(words):
            w1, w2 = status_words(word)
            if w2 & AMP_FAULT_BIT:
                raise CosimError(
                    self.name, "motor status", self.time_s, f"motor {i + 1}: amplifier fault"
                )
            if w2 & FATAL_FE_BIT:
                raise CosimError(
                    self.name, "motor status", self.time_s, f"motor {i + 1}: fatal following error"
                )
            if self._started and not w1 & AMP_ENABLED_BIT:
                raise CosimError(
                    self.name,
                    "motor status",
                    self.time_s,
                    f"motor {i + 1} was killed (amplifier off)",
                )
        # over the servo cycles that really passed (a late tick is longer)
        if self._last_counts is not None:
            cycles = max(1, (servo_counter - self._last_servo_counter) % 2**24)
            jump = np.abs(counts - self._last_counts)
            limit = MAX_MOTOR_SPEED_RAD_PER_S * cycles * self.servo_period_s / COUNT_RAD + 1.0
            worst = int(np.argmax(jump))
            if jump[worst] > limit:
                raise CosimError(
                    self.name,
                    "encoder check",
                    self.time_s,
                    f"motor {worst + 1}: encoder jumped {jump[worst]:.0f} counts in {cycles} servo cycles "
                    f"(at most {limit:.0f} at 6000 rpm): glitch or lost counts",
                )
        self._last_counts, self._last_servo_counter = counts, servo_counter

    def terminate(self) -> None:
        """Kill every motor (Ctrl-K) and confirm it, then stop the simulator."""
        try:
            if getattr(self, "pmac", None) is None:
                self.motors_report = (
                    "never connected: no command reached the motors (they start killed)"
                )
            else:
                self.motors_report = self._kill_all()
        finally:
            if self._side is not None:
                self._side_file.close()
                self._side.close()
            if self._scheduling_before is not None:
                restore(self._scheduling_before)
                self._scheduling_before = None
            if self._simulator is not None:
                self._simulator.stop()  # and this thread has its cores back
                self._simulator, self.reserved_cpus = None, set()


def status_words(word: str) -> tuple[int, int]:
    """A motor's ``#n?`` reply (12 hex digits) as its two 24-bit status words."""
    return int(word[:6], 16), int(word[6:], 16)
