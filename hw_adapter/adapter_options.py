"""The PMAC adapter's scenario options (``[components.plant]`` with ``type = "pmac"``), checked
whole when the component is made: each is named with its value and what is allowed."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from component_api.errors import ScenarioError, option_number
from hw_adapter.clock import TICK_CLOCKS
from hw_adapter.realtime_priority import RealtimePriorityError, check_priority

# Default reply limits. In real time a reply later than 50 ms has missed dozens of ticks; in
# lock-step, simulated time waits for the reply, so only a controller that hangs should stop the
# run, not a busy host (a loaded test machine was seen taking 60 ms for one lock-step reply).
MAX_REPLY_S = {"realtime": 0.05, "lockstep": 0.5}
FAULT_COMMANDS = {
    "amplifier": "FAULT AMP {motor}",
    "encoder_glitch": "FAULT GLITCH {motor} {counts}",
    "following_error": "FAULT FOLLOWING {motor}",
    "slow": "FAULT SLOW {ms}",
    "drop": "FAULT DROP",
}
SERVO_CLOCKS = ("auto", "spin", "sleep")


@dataclass(frozen=True)
class AdapterOptions:
    mode: str
    geometry: str
    amp_gain: float
    max_reply_s: float
    delay_cycles: int
    servo_clock: str
    tick_clock: str
    rt_priority: Any
    faults: list[dict]

    @classmethod
    def from_table(cls, name: str, options: dict) -> AdapterOptions:
        """The options of component ``name``, or ScenarioError naming the first bad one."""
        mode = str(options.get("mode", "lockstep"))
        if mode not in ("lockstep", "realtime"):
            raise ScenarioError(
                [f"components.{name}.mode = {mode!r} is not 'lockstep' or 'realtime'"]
            )
        geometry = str(options.get("geometry", "feasible"))
        amp_gain = float(options.get("amp_gain_N_m_per_V", 0.127))
        max_reply_s = option_number(
            name, "max_reply_s", options.get("max_reply_s", MAX_REPLY_S[mode]), "seconds", 0.0
        )
        delay_cycles = int(options.get("command_delay_cycles", 0))
        if delay_cycles < 0 or (delay_cycles and mode != "lockstep"):
            raise ScenarioError(
                [
                    (
                        f"components.{name}.command_delay_cycles = {delay_cycles}: allowed 0 or more, "
                        "and only in lock-step mode (real time has its own latency)"
                    )
                ]
            )
        servo_clock = str(options.get("servo_clock", "auto"))
        if servo_clock not in SERVO_CLOCKS:
            raise ScenarioError(
                [f"components.{name}.servo_clock = {servo_clock!r} is not one of {SERVO_CLOCKS}"]
            )
        tick_clock = str(options.get("tick_clock", "sleep-spin"))
        if tick_clock not in TICK_CLOCKS:
            raise ScenarioError(
                [
                    f"components.{name}.tick_clock = {tick_clock!r} is not one of {tuple(TICK_CLOCKS)}"
                ]
            )
        if "tick_clock" in options and mode != "realtime":
            raise ScenarioError(
                [
                    (
                        f"components.{name}.tick_clock = {tick_clock!r}: only in real-time mode "
                        "(lock-step waits for no clock)"
                    )
                ]
            )
        rt_priority = options.get("rt_priority")
        if rt_priority is not None:
            try:
                check_priority(rt_priority, f"components.{name}.rt_priority")
            except (ValueError, RealtimePriorityError) as exc:
                raise ScenarioError([str(exc)]) from None
            if mode != "realtime":
                raise ScenarioError(
                    [
                        (
                            f"components.{name}.rt_priority = {rt_priority}: only in real-time mode "
                            "(lock-step runs on no clock)"
                        )
                    ]
                )
        faults = sorted(
            (dict(f) for f in options.get("faults", [])), key=lambda f: f.get("at_s", 0.0)
        )
        for f in faults:
            if f.get("kind") not in FAULT_COMMANDS:
                raise ScenarioError(
                    [
                        f"components.{name}.faults: kind {f.get('kind')!r} is not one of {sorted(FAULT_COMMANDS)}"
                    ]
                )
        return cls(
            mode,
            geometry,
            amp_gain,
            max_reply_s,
            delay_cycles,
            servo_clock,
            tick_clock,
            rt_priority,
            faults,
        )
