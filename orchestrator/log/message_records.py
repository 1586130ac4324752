"""MCAP Message records of a block of logged rows, assembled in compiled code.

A logged row becomes seven messages (docs/log-format.md), each made from a template over the
numbers of the row's columns. Protobuf: tag and length bytes around the doubles' own eight
bytes each (``orchestrator.log.protobuf_schemas``). JSON, described here: literal bytes
(``{"t":``, ``,"X":[``, ``,``, ``]``, ``}``) and the numbers of some of the row's columns, in
the text orjson writes for them. orjson writes a block's whole number
matrix in one call; :func:`number_spans` finds where each number's text is in it, and
:func:`assemble_records` copies the templates' literals and numbers, each message behind its
Message record head (opcode 0x05, record length, channel id, sequence 0, log time, publish
time = log time), into one buffer. Messages made elsewhere (the Foxglove scene, a few rows in
a hundred) go in after the row they belong to.

A template is a list of ops, each a pair (first, last): first >= 0 is the text of the row's
columns first..last, copied in one piece with the commas orjson put between them; first < 0
the literal -first - 1 of the literal pool. (A field's columns are consecutive, so a field of
six numbers is one op, not eleven.)
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from wdpr.jit import kernel

MESSAGE_OPCODE = 0x05
# opcode 1, record length 8, channel id 2, sequence 4, log time 8, publish time 8
MESSAGE_HEAD_BYTES = 31
MESSAGE_FIXED_BYTES = 22  # the record length's share of the head: channel id, sequence, two times
NUMBER_TEXT_MAX_BYTES = 24  # orjson's longest number, "-2.2250738585072014e-308"
_OPEN, _CLOSE, _COMMA = 91, 93, 44  # "[", "]", ","


TEXT_MAX_BYTES = 2**31 - 1  # a block of 512 logged rows is about 1.2 MB of text
_DELIMITERS = np.zeros(256, dtype=np.uint8)
_DELIMITERS[[_OPEN, _CLOSE, _COMMA]] = 1


@kernel
def number_spans(text: np.ndarray, starts: np.ndarray, ends: np.ndarray) -> int:
    """Where each number's text begins and ends (exclusive) in orjson's text of a 2-D array,
    ``[[a,b],[c,d]]``, row by row; returns how many numbers there are (at most len(starts)).

    Two passes: every delimiter's position (without a branch: a position is always stored and
    kept only at a delimiter), then a number wherever two delimiters are more than one apart.
    Positions are int32 (half the memory traffic): the text must be shorter than TEXT_MAX_BYTES."""
    delimiters = np.empty(len(text) + 1, dtype=np.int32)
    n = 0
    for pos in range(len(text)):
        delimiters[n] = pos
        # an integer sum (a uint8 one would wrap)
        n += int(_DELIMITERS[text[pos]])
    k, room = 0, len(starts)
    for i in range(n - 1):
        a, b = delimiters[i] + 1, delimiters[i + 1]
        if b > a:
            if k == room:
                return k + 1  # more numbers than room: the caller's check fails
            starts[k], ends[k] = a, b
            k += 1
    return k


@kernel
def _copy(out: np.ndarray, p: int, source: np.ndarray, a: int, b: int) -> int:
    """source[a:b] into out from p on; returns the end. (A loop, four bytes a turn: the copies
    are 10-200 bytes, for which numba's slice assignment costs 50 % more, a plain loop 15 %.)"""
    n = b - a
    i = 0
    while i + 4 <= n:
        out[p + i] = source[a + i]
        out[p + i + 1] = source[a + i + 1]
        out[p + i + 2] = source[a + i + 2]
        out[p + i + 3] = source[a + i + 3]
        i += 4
    while i < n:
        out[p + i] = source[a + i]
        i += 1
    return p + n


@kernel
def _put_u64(out: np.ndarray, pos: int, value: int, n_bytes: int) -> None:
    for i in range(n_bytes):
        out[pos + i] = (value >> (8 * i)) & 0xFF


@kernel
def _put_head(out: np.ndarray, pos: int, payload_bytes: int, channel: int, t_ns: int) -> None:
    out[pos] = MESSAGE_OPCODE
    _put_u64(out, pos + 1, MESSAGE_FIXED_BYTES + payload_bytes, 8)
    _put_u64(out, pos + 9, channel, 2)
    _put_u64(out, pos + 11, 0, 4)
    _put_u64(out, pos + 15, t_ns, 8)
    _put_u64(out, pos + 23, t_ns, 8)


class TemplateArrays(NamedTuple):
    """Message templates as arrays (see the module docstring; made by :class:`Templates`)."""

    ops: np.ndarray  # (n, 2) int64: template g is ops[op_bounds[g]:op_bounds[g + 1]]
    op_bounds: np.ndarray
    literals: np.ndarray  # uint8: literal l is literals[literal_bounds[l]:literal_bounds[l + 1]]
    literal_bounds: np.ndarray


class ExtraMessages(NamedTuple):
    """Messages made elsewhere, each to follow one row's: message e after row rows[e]
    (ascending), its JSON data[bounds[e]:bounds[e + 1]] on channel channels[e] at times_ns[e]."""

    rows: np.ndarray
    data: np.ndarray
    bounds: np.ndarray
    channels: np.ndarray
    times_ns: np.ndarray

    @classmethod
    def pack(cls, messages: list[tuple[int, int, int, bytes]]) -> ExtraMessages:
        """From (row, channel, log time in ns, JSON) tuples, rows ascending."""

        def column(i: int) -> np.ndarray:
            return np.array([m[i] for m in messages], dtype=np.int64)

        data = b"".join(m[3] for m in messages)
        return cls(
            column(0),
            np.frombuffer(data or b"\0", dtype=np.uint8),
            np.cumsum([0] + [len(m[3]) for m in messages]).astype(np.int64),
            column(1),
            column(2),
        )


class Records(NamedTuple):
    """Where :func:`assemble_records` writes: the records one after another, and each one's
    channel, log time and end in ``records``."""

    records: np.ndarray  # uint8, large enough
    channels: np.ndarray
    times_ns: np.ndarray
    ends: np.ndarray


@kernel
def assemble_records(
    text: np.ndarray,
    starts: np.ndarray,
    ends: np.ndarray,
    n_columns: int,
    present: np.ndarray,
    times_ns: np.ndarray,
    channels: np.ndarray,
    templates: TemplateArrays,
    extra: ExtraMessages,
    out: Records,
) -> int:
    """Write the Message records of every row's templates, in row order, a row's templates in
    order, then the extra messages that follow it; returns the number of messages.

    text, starts, ends: orjson's text of the rows' numbers (uint8) and each number's span, row
    by row, n_columns a row; present[r, g]: whether row r has message g; times_ns[r, g]: its
    log time; channels[g]: its channel; templates: TemplateArrays; extra: ExtraMessages;
    out: Records.
    """
    ops, op_bounds, literals, literal_bounds = templates
    records = out.records
    pos, m, e = 0, 0, 0
    for r in range(present.shape[0]):
        for g in range(present.shape[1]):
            if not present[r, g]:
                continue
            p = pos + MESSAGE_HEAD_BYTES
            row = r * n_columns
            for j in range(op_bounds[g], op_bounds[g + 1]):
                first = ops[j, 0]
                if first >= 0:
                    p = _copy(records, p, text, starts[row + first], ends[row + ops[j, 1]])
                else:
                    p = _copy(
                        records, p, literals, literal_bounds[-first - 1], literal_bounds[-first]
                    )
            _put_head(records, pos, p - pos - MESSAGE_HEAD_BYTES, channels[g], times_ns[r, g])
            out.channels[m], out.times_ns[m], out.ends[m] = channels[g], times_ns[r, g], p
            pos, m = p, m + 1
        while e < len(extra.rows) and extra.rows[e] == r:
            a, b = extra.bounds[e], extra.bounds[e + 1]
            p = _copy(records, pos + MESSAGE_HEAD_BYTES, extra.data, a, b)
            _put_head(records, pos, b - a, extra.channels[e], extra.times_ns[e])
            out.channels[m], out.times_ns[m], out.ends[m] = extra.channels[e], extra.times_ns[e], p
            pos, m, e = p, m + 1, e + 1
    return m


MESSAGE_INDEX_OPCODE = 0x07
# opcode 1, record length 8, channel id 2, byte length of the entries 4
MESSAGE_INDEX_HEAD_BYTES = 15


@kernel
def message_index_records(
    channels: np.ndarray,
    times_ns: np.ndarray,
    offsets: np.ndarray,
    out: np.ndarray,
    order: np.ndarray,
    record_starts: np.ndarray,
) -> int:
    """A chunk's MessageIndex records, one per channel, in the order of each channel's first
    message (as the mcap Writer's), its entries (log time, offset in the chunk) in chunk order.
    Writes them into ``out`` (15 bytes a channel + 16 a message), each channel's id into
    ``order`` and where its record begins into ``record_starts`` (room for the largest channel
    id + 1); returns the number of channels."""
    n_ids = 0
    for c in channels:
        n_ids = max(n_ids, c + 1)
    counts = np.zeros(n_ids, dtype=np.int64)
    n_channels = 0
    for c in channels:
        if counts[c] == 0:
            order[n_channels] = c
            n_channels += 1
        counts[c] += 1
    fill = np.zeros(n_ids, dtype=np.int64)  # where the next entry of each channel goes
    pos = 0
    for j in range(n_channels):
        c = order[j]
        record_starts[j] = pos
        out[pos] = MESSAGE_INDEX_OPCODE
        _put_u64(out, pos + 1, 6 + 16 * counts[c], 8)
        _put_u64(out, pos + 9, c, 2)
        _put_u64(out, pos + 11, 16 * counts[c], 4)
        fill[c] = pos + MESSAGE_INDEX_HEAD_BYTES
        pos += MESSAGE_INDEX_HEAD_BYTES + 16 * counts[c]
    for i in range(len(channels)):
        c = channels[i]
        _put_u64(out, fill[c], times_ns[i], 8)
        _put_u64(out, fill[c] + 8, offsets[i], 8)
        fill[c] += 16
    return n_channels


class Templates:
    """Message templates as ops over a literal pool (see the module docstring)."""

    def __init__(
        self, separator: bytes = b",", number_bytes: int = NUMBER_TEXT_MAX_BYTES + 1
    ) -> None:
        """separator: what the numbers' text has between two columns of a row (JSON: a comma;
        the raw doubles of a protobuf message: nothing); number_bytes: the most a column's text
        takes, its separator included."""
        self._literals: dict[bytes, int] = {}
        self._templates: list[list[tuple[int, int]]] = []
        self._separator, self._number_bytes = separator, number_bytes

    def add(self, parts: list[bytes | int]) -> int:
        """A template of literal bytes and column numbers, in order; returns its index. Columns
        c, c + 1, .. with the separator between each are joined into one op."""
        ops: list[tuple[int, int]] = []
        separator = (
            -1 - self._literals.setdefault(self._separator, len(self._literals))
            if self._separator
            else None
        )
        for part in parts:
            if isinstance(part, bytes):
                if part:
                    ops.append((-1 - self._literals.setdefault(part, len(self._literals)), 0))
                continue
            c = int(part)
            if separator is None and ops and ops[-1][0] >= 0 and ops[-1][1] == c - 1:
                ops[-1] = (ops[-1][0], c)
            elif (
                separator is not None
                and len(ops) >= 2
                and ops[-1][0] == separator
                and ops[-2][0] >= 0
                and ops[-2][1] == c - 1
            ):
                ops.pop()
                ops[-1] = (ops[-1][0], c)
            else:
                ops.append((c, c))
        self._templates.append(ops)
        return len(self._templates) - 1

    def arrays(self) -> tuple[TemplateArrays, np.ndarray]:
        """The templates as arrays, and the most bytes a message of each takes."""
        ops = np.array(
            [op for t in self._templates for op in t] or np.zeros((0, 2)), dtype=np.int64
        ).reshape(-1, 2)
        op_bounds = np.cumsum([0] + [len(t) for t in self._templates]).astype(np.int64)
        pool = list(self._literals)  # in index order (dicts keep insertion order)
        literals = np.frombuffer(b"".join(pool), dtype=np.uint8)
        literal_bounds = np.cumsum([0] + [len(p) for p in pool]).astype(np.int64)
        most = np.array(
            [
                MESSAGE_HEAD_BYTES
                + sum(
                    self._number_bytes * (last - first + 1) if first >= 0 else len(pool[-first - 1])
                    for first, last in t
                )
                for t in self._templates
            ],
            dtype=np.int64,
        )
        return TemplateArrays(ops, op_bounds, literals, literal_bounds), most
