"""A protobuf signal topic's messages read back in bulk (orchestrator.log.scan's chunks): one
compiled pass over a chunk's messages writes each double where its field's columns are.

The fields and their order come from the channel's schema (a FileDescriptorSet); a vector's
length from the topic's first message, decoded by google.protobuf. The pass reads protobuf's
wire format as any parser does (fields in any order, a vector packed or not, unknown fields
skipped, a scalar that is absent 0 as proto3 says), so it does not depend on the recorder's
layout; a message it cannot take (a vector of another length, a field of another type, bytes
that are not protobuf) makes the topic fall back to google.protobuf, one call a message, with
the same arrays (tested). Written by hand because no protobuf library decodes a million
messages a second into columns, and a loop over bytes runs fast only compiled.
"""

from __future__ import annotations

import numpy as np
from google.protobuf import descriptor_pb2

from orchestrator.log.protobuf_schemas import (
    FIXED32,
    FIXED64,
    LENGTH_DELIMITED,
    VARINT,
    as_numbers,
    message_class,
)
from wdpr.jit import kernel

MESSAGE_HEAD = 2 + 4 + 8 + 8  # channel id, sequence, log time, publish time


@kernel
def _varint(buf: np.ndarray, i: int, end: int) -> tuple[int, int]:
    """(value, position after it); position -1 if it runs past ``end`` or is over 10 bytes."""
    value, shift = 0, 0
    while i < end and shift < 70:
        b = int(buf[i])
        value |= (b & 0x7F) << shift
        i += 1
        if b < 0x80:
            return value, i
        shift += 7
    return 0, -1


@kernel
def _fixed64(buf: np.ndarray, i: int) -> int:
    value = 0
    for b in range(8):
        value |= int(buf[i + b]) << (8 * b)
    return value


@kernel
def decode_doubles(
    buf: np.ndarray,
    starts: np.ndarray,
    lengths: np.ndarray,
    column_of: np.ndarray,
    size_of: np.ndarray,
    out_bits: np.ndarray,
) -> int:
    """The double fields of the messages buf[start + 22 : start + length] into the rows of
    ``out_bits`` (a uint64 view of a float64 array, zero-filled): field number f's values at
    columns column_of[f] .. column_of[f] + size_of[f] - 1 (column_of[f] < 0: not a double field
    of the schema, skipped). Returns -1, or the first message that does not fit (a vector of
    another length, a known field of another wire type, bytes that are not protobuf)."""
    n_fields = column_of.shape[0]
    counts = np.zeros(n_fields, dtype=np.int64)
    for m in range(starts.shape[0]):
        counts[:] = 0
        i, end = starts[m] + MESSAGE_HEAD, starts[m] + lengths[m]
        while i < end:
            key, i = _varint(buf, i, end)
            if i < 0:
                return m
            number, wire = key >> 3, key & 7
            known = 0 < number < n_fields and column_of[number] >= 0
            if wire == FIXED64:
                if i + 8 > end:
                    return m
                if known:
                    if counts[number] >= size_of[number]:
                        return m
                    out_bits[m, column_of[number] + counts[number]] = _fixed64(buf, i)
                    counts[number] += 1
                i += 8
            elif wire == LENGTH_DELIMITED:
                length, i = _varint(buf, i, end)
                if i < 0 or i + length > end:
                    return m
                if known:
                    if length % 8 or counts[number] + length // 8 > size_of[number]:
                        return m
                    for k in range(length // 8):
                        out_bits[m, column_of[number] + counts[number]] = _fixed64(buf, i + 8 * k)
                        counts[number] += 1
                i += length
            elif wire == VARINT and not known:
                _, i = _varint(buf, i, end)
                if i < 0:
                    return m
            elif wire == FIXED32 and not known:
                i += 4
            else:
                return m
        if i != end:
            return m
        for f in range(n_fields):
            # a vector must be whole; a scalar may be absent (0)
            if column_of[f] >= 0 and size_of[f] > 1 and counts[f] != size_of[f]:
                return m
    return -1


class ProtobufTopic:
    """One protobuf channel's messages, chunk by chunk: decoded in bulk when every message has
    the first one's vector lengths, else one by one by google.protobuf (see the module docstring)."""

    def __init__(self, schema_name: str, schema_data: bytes) -> None:
        self._class = message_class(schema_name, schema_data)
        self._doubles = _double_fields(schema_name, schema_data)
        self.count = 0
        self._blocks: list[np.ndarray] = []
        self._sources: list[tuple[bytes, np.ndarray, np.ndarray]] = []
        self._layout: list[tuple[str, int]] | None = None  # (field, size; 0 a scalar)
        self._column_of = self._size_of = np.zeros(0, dtype=np.int64)
        self._bulk = True

    def add(self, data: bytes, buf: np.ndarray, starts: np.ndarray, lengths: np.ndarray) -> None:
        self._sources.append((data, starts, lengths))
        self.count += len(starts)
        if not self._bulk:
            return
        if self._layout is None and not self._first(data, int(starts[0]), int(lengths[0])):
            return
        width = int(self._size_of.sum())
        block = np.zeros((len(starts), width), dtype=np.float64)
        if (
            decode_doubles(
                buf, starts, lengths, self._column_of, self._size_of, block.view(np.uint64)
            )
            >= 0
        ):
            self._bulk = False
            return
        self._blocks.append(block)

    def _first(self, data: bytes, start: int, length: int) -> bool:
        """The layout from the first message; False (one by one from now) if it has a field
        that is not a double or a vector of doubles."""
        first = as_numbers(self._class.FromString(data[start + MESSAGE_HEAD : start + length]))
        if set(first) != set(self._doubles) or "t" not in first:
            self._bulk = False
            return False
        self._layout = [(f, len(v) if isinstance(v, list) else 0) for f, v in first.items()]
        top = max(self._doubles.values()) + 1
        self._column_of = np.full(top, -1, dtype=np.int64)
        self._size_of = np.zeros(top, dtype=np.int64)
        column = 0
        for field, size in self._layout:
            number = self._doubles[field]
            self._column_of[number], self._size_of[number] = column, max(size, 1)
            column += max(size, 1)
        return True

    def arrays(self) -> dict[str, np.ndarray]:
        if self._bulk and self._layout is not None:
            rows, out, col = np.concatenate(self._blocks), {}, 0
            for field, size in self._layout:
                out[field] = rows[:, col] if size == 0 else rows[:, col : col + size]
                col += max(size, 1)
        else:
            messages = [
                as_numbers(self._class.FromString(data[s + MESSAGE_HEAD : s + n]))
                for data, starts, lengths in self._sources
                for s, n in zip(starts.tolist(), lengths.tolist(), strict=True)
            ]
            out = {k: np.array([m[k] for m in messages], dtype=float) for k in messages[0]}
        return in_time_order(out)


def _double_fields(schema_name: str, schema_data: bytes) -> dict[str, int]:
    """Field name -> number of a message's fields, if every one is a double (else empty)."""
    double = descriptor_pb2.FieldDescriptorProto.TYPE_DOUBLE
    package, _, name = schema_name.rpartition(".")
    for file in descriptor_pb2.FileDescriptorSet.FromString(schema_data).file:
        if file.package != package:
            continue
        for message in file.message_type:
            if message.name == name:
                fields: dict[str, int] = {f.name: f.number for f in message.field}
                if all(f.type == double for f in message.field):
                    return fields
                return {}
    return {}


def in_time_order(fields: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """A topic's fields sorted by ``t`` (stable), each a contiguous array; a topic already in
    time order, as a log's are, is not sorted."""
    t = fields["t"]
    if np.all(t[1:] >= t[:-1]):
        return {k: np.ascontiguousarray(v) for k, v in fields.items()}
    order = np.argsort(t, kind="stable")
    return {k: np.ascontiguousarray(v[order]) for k, v in fields.items()}
