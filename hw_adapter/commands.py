"""The Turbo PMAC online command subset, parsed and dispatched to a device. No sockets, no time.

A line holds commands run together or separated by spaces: ``#1O10#2O10``, ``#1P#2P``,
``i20..23``, ``i6=1 i3=2 ver``. ``#n`` (motor) and ``&n`` (coordinate system) are modal per
connection (:class:`Session`). Each query adds one reply line, in order. The first error stops
the line and is the whole reply (the usual assumption; the real controller's behaviour is
unverified, see shared/reference/pmac-ethernet.md).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from enum import IntEnum
from typing import Protocol


class PmacErrorCode(IntEnum):
    COMMAND_NOT_ALLOWED_WHILE_RUNNING = 1
    UNRECOGNISED_COMMAND = 3
    ILLEGAL_PARAMETER = 5  # out-of-range variable number or value (code choice unverified)
    MOTOR_NOT_ACTIVATED = 9  # code choice unverified


class PmacCommandError(ValueError):
    def __init__(self, code: PmacErrorCode, detail: str) -> None:
        self.code = code
        super().__init__(f"ERR{int(code):03d}: {detail}")


class Device(Protocol):
    """What the parser asks of the controller (implemented by hw_adapter.servo.ServoCore)."""

    n_motors: int

    def get_variable(self, kind: str, number: int) -> str: ...
    def set_variable(self, kind: str, number: int, value: float) -> None: ...
    def open_loop(self, motor: int, percent: float) -> None: ...
    def kill(self, motor: int) -> None: ...
    def kill_all(self) -> None: ...
    def close_loop(self, motor: int) -> None: ...
    def jog(self, motor: int, kind: str, target_counts: float | None) -> None: ...
    def home(self, motor: int) -> None: ...
    def report(self, motor: int, what: str) -> str: ...
    def motor_status(self, motor: int) -> str: ...
    def cs_status(self, cs: int) -> str: ...
    def global_status(self) -> str: ...
    def feedrate(self, cs: int) -> str: ...
    def set_feedrate(self, cs: int, percent: float) -> None: ...
    def identity(self, what: str) -> str: ...
    def reset(self) -> None: ...


@dataclass
class Session:
    """Modal addressing of one connection."""

    motor: int = 1
    cs: int = 1


VARIABLE = re.compile(
    r"([IPQM])(\d+)(?:\.\.(\d+))?(?:=(\$[0-9A-F]+|[-+]?\d*\.?\d+(?:E[-+]?\d+)?))?"
)
NUMBER = re.compile(r"[-+]?\d*\.?\d+")
DIGITS = re.compile(r"\d+")
WORDS = ("VER", "CID", "SAVE", "$$$")
WORD_INITIALS = frozenset(w[0] for w in WORDS)
MAX_VARIABLE = {"I": 8191, "P": 8191, "Q": 8191, "M": 8191}
MAX_RANGE = 64  # values in one range query


def execute(line: str, session: Session, device: Device) -> list[str]:
    """Run one command line; the reply lines (without terminators). Raises PmacCommandError."""
    text, out, i = line.upper(), [], 0
    while i < len(text):
        ch = text[i]
        if ch in " \t\r\n":
            i += 1
        elif ch == "\x0b":  # Ctrl-K, also accepted inside a line
            device.kill_all()
            i += 1
        elif ch in "#&":
            m = DIGITS.match(text, i + 1)
            if not m:
                raise PmacCommandError(
                    PmacErrorCode.UNRECOGNISED_COMMAND, f"{ch} needs a number at {text[i:]!r}"
                )
            n = int(m.group())
            if ch == "#":
                if not 1 <= n <= device.n_motors:
                    raise PmacCommandError(
                        PmacErrorCode.ILLEGAL_PARAMETER, f"motor #{n} (1..{device.n_motors})"
                    )
                session.motor = n
            else:
                if not 1 <= n <= 16:
                    raise PmacCommandError(
                        PmacErrorCode.ILLEGAL_PARAMETER, f"coordinate system &{n} (1..16)"
                    )
                session.cs = n
            i += 1 + len(m.group())
        elif ch == "?":
            if text.startswith("???", i):
                out.append(device.global_status())
                i += 3
            elif text.startswith("??", i):
                out.append(device.cs_status(session.cs))
                i += 2
            else:
                out.append(device.motor_status(session.motor))
                i += 1
        elif ch in WORD_INITIALS and any(text.startswith(w, i) for w in WORDS):
            word = next(w for w in WORDS if text.startswith(w, i))
            if word == "$$$":
                device.reset()
            elif word == "SAVE":
                pass  # nothing persists in a simulator
            else:
                out.append(device.identity(word))
            i += len(word)
        elif ch == "H" and text.startswith("HM", i):
            device.home(session.motor)
            i += 2
        elif ch == "J":
            i = _jog(text, i, session, device)
        elif ch in "IPQM" and i + 1 < len(text) and text[i + 1].isdigit():
            i = _variable(text, i, out, device)
        elif ch in "PVF":
            out.append(device.report(session.motor, ch))
            i += 1
        elif ch == "O":
            m = NUMBER.match(text, i + 1)
            if not m:
                raise PmacCommandError(
                    PmacErrorCode.UNRECOGNISED_COMMAND, f"O needs a value at {text[i:]!r}"
                )
            device.open_loop(session.motor, float(m.group()))
            i = m.end()
        elif ch == "K":
            device.kill(session.motor)
            i += 1
        elif ch == "%":  # the addressed coordinate system's feed-rate override: query or set
            m = NUMBER.match(text, i + 1)
            if m:
                device.set_feedrate(session.cs, float(m.group()))
                i = m.end()
            else:
                out.append(device.feedrate(session.cs))
                i += 1
        else:
            raise PmacCommandError(PmacErrorCode.UNRECOGNISED_COMMAND, f"{text[i:]!r}")
    return out


def _jog(text: str, i: int, session: Session, device: Device) -> int:
    nxt = text[i + 1 : i + 2]
    if nxt == "/":
        device.close_loop(session.motor)
        return i + 2
    if nxt in ("+", "-"):
        device.jog(session.motor, nxt, None)
        return i + 2
    if nxt == "=":
        m = NUMBER.match(text, i + 2)
        device.jog(session.motor, "=", float(m.group()) if m else None)
        return m.end() if m else i + 2
    raise PmacCommandError(PmacErrorCode.UNRECOGNISED_COMMAND, f"{text[i:]!r}")


def _variable(text: str, i: int, out: list[str], device: Device) -> int:
    m = VARIABLE.match(text, i)
    if m is None:
        raise PmacCommandError(PmacErrorCode.UNRECOGNISED_COMMAND, f"{text[i:]!r}")
    kind, first = m.group(1), int(m.group(2))
    last = int(m.group(3)) if m.group(3) else first
    if not (0 <= first <= last <= MAX_VARIABLE[kind]) or last - first >= MAX_RANGE:
        raise PmacCommandError(
            PmacErrorCode.ILLEGAL_PARAMETER,
            f"{kind}{first}..{last} (0..{MAX_VARIABLE[kind]}, at most {MAX_RANGE} at once)",
        )
    if m.group(4) is not None:
        raw = m.group(4)
        value = float(int(raw[1:], 16)) if raw.startswith("$") else float(raw)
        for n in range(first, last + 1):
            device.set_variable(kind, n, value)
    else:
        out.extend(device.get_variable(kind, n) for n in range(first, last + 1))
    return m.end()
