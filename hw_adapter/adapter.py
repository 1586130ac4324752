"""The hardware adapter: an orchestrator component with the plant FMU's ports that drives a
(simulated) Turbo PMAC over its Ethernet protocol instead of an FMU.

Per control tick: one batched line of open-loop commands (``#1O<c1>#2O<c2>...``, under 255
characters) carries the torques; time advances (lock-step: the side channel; real-time: the
wall clock); one query line reads every encoder (``#1P..#8P#1V..#8V``). The pose comes from the
measured wire lengths by the core's forward kinematics, L_i = L_i(X_home) - mu (theta_i -
theta_home,i) (wire stretch is not measured, as on the prototype), so the controller cannot tell
which plant it drives. Tensions are not measured: T and n_slack read 0.
"""

from __future__ import annotations

import math
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from dls_pmaclib.dls_pmacremote import PmacEthernetInterface

from orchestrator.errors import CosimError, ScenarioError
from wdpr.equilibrium import static_equilibrium
from wdpr.forward_kinematics import forward_kinematics
from wdpr.geometry import load_geometry
from wdpr.kinematics import pose_jacobian, wire_lengths
from wdpr.model import build_model
from wdpr.params import load_physical_params
from wdpr.trajectories import NOMINAL_POSE

from .servo import DAC_FULL_SCALE, DAC_FULL_SCALE_V, ENCODER_COUNTS_PER_REV

REPO = Path(__file__).resolve().parents[1]
N = 8
COUNT_RAD = 2 * math.pi / ENCODER_COUNTS_PER_REV


def _vec(name: str, n: int) -> list[str]:
    return [f"{name}[{i}]" for i in range(1, n + 1)]


class PmacAdapter:
    kind = "pmac"

    def __init__(self, name: str, options: dict):
        self.name = name
        self.inputs = _vec("tau", N) + _vec("w_ext", 6)
        self.outputs = (_vec("X", 6) + _vec("dX", 6) + _vec("theta", N) + _vec("dtheta", N) + _vec("T", N)
                        + _vec("L", N) + _vec("tau_hold", N) + ["n_slack"])
        self.in_values = np.zeros(len(self.inputs))
        self.out_values = np.zeros(len(self.outputs))
        self.mode = str(options.get("mode", "lockstep"))
        if self.mode not in ("lockstep", "realtime"):
            raise ScenarioError([f"components.{name}.mode = {self.mode!r} is not 'lockstep' or 'realtime'"])
        self.geometry_name = str(options.get("geometry", "feasible"))
        self.amp_gain = float(options.get("amp_gain_N_m_per_V", 0.127))
        params = load_physical_params()
        self.model = build_model(load_geometry(self.geometry_name), params)
        eq = static_equilibrium(self.model, NOMINAL_POSE, False, params.wire.tension_min_N, params.wire.tension_max_N)
        self.tau_hold = eq.tau0_N_m
        self.home_lengths = wire_lengths(self.model.frame_points_m, self.model.platform_points_m, NOMINAL_POSE)
        self._process = None
        self._side = None
        self.time_s = 0.0

    # ---- connection -----------------------------------------------------------------------
    def initialize(self, start_time_s: float) -> None:
        port, side = _free_port(), _free_port()
        args = [sys.executable, "-m", "orchestrator.cli", "pmac-sim", "--port", str(port), "--geometry", self.geometry_name]
        if self.mode == "lockstep":
            args += ["--lockstep", "--lockstep-port", str(side)]
        # stdout carries only the banner; the command log (stderr) is dropped so no pipe can fill
        self._process = subprocess.Popen(args, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
        banner = self._process.stdout.readline()
        if "simulated Turbo PMAC on" not in banner:
            raise CosimError(self.name, "pmac-sim start", start_time_s, banner or "no output")
        self.pmac = PmacEthernetInterface(timeout=5.0)
        self.pmac.setConnectionParams("127.0.0.1", port)
        error = self.pmac.connect()
        if error:
            raise CosimError(self.name, "connect", start_time_s, error)
        if self.mode == "lockstep":
            self._side = socket.create_connection(("127.0.0.1", side), timeout=5.0)
            self._side_file = self._side.makefile("rwb")
        ivars = self._ask("i10 i169")
        self.servo_period_s = float(ivars[0]) / 8_388_608 * 1e-3
        self.dac_limit = float(ivars[1])
        self._theta_home = None
        self._wall0 = time.perf_counter()
        self.time_s = start_time_s
        self._read()

    def _ask(self, line: str) -> list[str]:
        reply, ok = self.pmac.sendCommand(line)
        if not ok or reply.startswith("\x07"):
            raise CosimError(self.name, f"PMAC command {line!r}", self.time_s, repr(reply))
        return reply.split("\r")[:-1]

    def _advance_cycles(self, cycles: int) -> None:
        self._side_file.write(f"ADVANCE {cycles}\n".encode())
        self._side_file.flush()
        answer = self._side_file.readline()
        if not answer.startswith(b"OK"):
            raise CosimError(self.name, "lock-step ADVANCE", self.time_s, repr(answer))

    # ---- one tick -------------------------------------------------------------------------
    def advance(self, t: float, h: float) -> None:
        tau = self.in_values[:N]
        percent = tau / (self.amp_gain * DAC_FULL_SCALE_V * self.dac_limit / DAC_FULL_SCALE) * 100.0
        line = "".join(f"#{i + 1}O{p:.4f}" for i, p in enumerate(percent))
        assert len(line) < 255, line  # the common client packs the length in one byte
        self._ask(line)
        if self.mode == "lockstep":
            self._advance_cycles(max(1, round(h / self.servo_period_s)))
        else:
            delay = self._wall0 + t + h - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
        self.time_s = t + h
        self._read()

    def _read(self) -> None:
        values = [float(v) for v in self._ask("".join(f"#{i}P" for i in range(1, N + 1)) + "".join(f"#{i}V" for i in range(1, N + 1)))]
        counts, per_cycle = np.array(values[:N]), np.array(values[N:])
        theta = counts * COUNT_RAD
        if self._theta_home is None:
            self._theta_home = theta.copy()
        dtheta = per_cycle * COUNT_RAD / self.servo_period_s
        mu = self.model.mu_m_per_rad
        lengths = self.home_lengths - mu * (theta - self._theta_home)
        guess = self.out_values[:6] if np.any(self.out_values[:6]) else NOMINAL_POSE
        pose, _ = forward_kinematics(self.model.frame_points_m, self.model.platform_points_m, lengths, guess,
                                     residual_tol_m=1e-3)
        J = pose_jacobian(self.model.frame_points_m, self.model.platform_points_m, pose)
        dpose = np.linalg.lstsq(J, -mu * dtheta, rcond=None)[0]
        self.out_values[:] = np.concatenate([pose, dpose, theta, dtheta, np.zeros(N), lengths, self.tau_hold, [0.0]])

    def terminate(self) -> None:
        """Kill every motor (Ctrl-K), then stop the simulator."""
        try:
            if getattr(self, "pmac", None) is not None and self.pmac.isConnectionOpen:
                self.pmac.sendCommand("\x0b")
                self.pmac.disconnect()
        finally:
            if self._side is not None:
                self._side_file.close()
                self._side.close()
            if self._process is not None:
                self._process.terminate()
                self._process.wait(10)
                self._process.stdout.close()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]
