"""An FMU state as bytes: what fmi2GetFMUstate gives and fmi2SetFMUstate takes (the C layer
serialises it as it is).

Layout: [header length, 8 bytes little-endian][JSON header][the arrays' bytes, in the header's
order][SHA-256 of everything before]. The header holds the model name, the time, the phase, the
String values and each array's [name, dtype, shape]. A state is checked whole before a slave
applies any of it (:func:`decode_state`, :func:`state_problems`): a corrupted one fails its
digest, a well-formed one that does not fit this instance names why.
"""

from __future__ import annotations

import hashlib
import json
import math
import operator
from typing import Any

import numpy as np

from fmu_runtime.errors import FmiCallError

DIGEST_BYTES = hashlib.sha256().digest_size


def encode_state(header: dict[str, Any], arrays: dict[str, np.ndarray]) -> bytes:
    """The bytes of a state: ``header`` (JSON-able) with the arrays' layout added, then the
    arrays, then the digest."""
    described = {**header, "arrays": [[n, str(a.dtype), list(a.shape)] for n, a in arrays.items()]}
    blob = json.dumps(described).encode()
    body = (
        len(blob).to_bytes(8, "little")
        + blob
        + b"".join(np.ascontiguousarray(a).tobytes() for a in arrays.values())
    )
    return body + hashlib.sha256(body).digest()


def decode_state(
    state: bytes, what: str
) -> tuple[dict[str, Any], dict[str, np.ndarray], list[str]]:
    """(header, arrays, problems of its layout) of a state whose digest holds and whose header
    reads; FmiCallError starting with ``what`` otherwise."""
    if len(state) < 8 + DIGEST_BYTES:
        raise FmiCallError(f"{what} ({len(state)} bytes)")
    body = state[:-DIGEST_BYTES]
    if hashlib.sha256(body).digest() != state[-DIGEST_BYTES:]:
        raise FmiCallError(f"{what}: it is corrupt (its SHA-256 does not match its content)")
    try:
        n = int.from_bytes(body[:8], "little")
        header = json.loads(body[8 : 8 + n])
        offset, arrays = 8 + n, {}
        for name, dtype, shape in header["arrays"]:
            count = int(np.prod(shape))
            arrays[str(name)] = (
                np.frombuffer(body, dtype=dtype, count=count, offset=offset).reshape(shape).copy()
            )
            offset += count * np.dtype(dtype).itemsize
        operator.itemgetter("model", "time_s", "phase", "strings")(header)  # all there
    except (ValueError, KeyError, TypeError) as exc:
        raise FmiCallError(f"{what} ({type(exc).__name__}: {exc})") from exc
    layout = [] if offset == len(body) else [f"its arrays take {offset} of its {len(body)} bytes"]
    return header, arrays, layout


def state_problems(
    header: dict[str, Any],
    arrays: dict[str, np.ndarray],
    model: str,
    phases: frozenset[str],
    strings: int,
    values: dict[str, np.ndarray],
) -> list[str]:
    """Why a decoded state does not fit an instance of ``model`` whose value arrays are
    ``values`` (name -> array) and that has ``strings`` String values; [] if it does."""
    problems = []
    if header["model"] != model:
        problems.append(f"it is a state of {header['model']!r}")
    time_s = header["time_s"]
    if not isinstance(time_s, (int, float)) or not math.isfinite(time_s):
        problems.append(f"its time {time_s!r} is not a finite number")
    if header["phase"] not in phases:
        problems.append(f"its phase {header['phase']!r} is not one of {sorted(phases)}")
    given = header["strings"]
    if not (
        isinstance(given, list) and len(given) == strings and all(isinstance(v, str) for v in given)
    ):
        problems.append(f"its strings are not {strings} strings")
    for name, own in values.items():
        got = arrays.get(name)
        if got is None or got.dtype != own.dtype or got.shape != own.shape:
            kind = name.split(".", 1)[-1]
            problems.append(f"its {kind} values are not {own.shape[0]} of {own.dtype}")
    return problems
