"""The protobuf signal topics' messages read back in bulk (orchestrator.log.scan's chunks): one
compiled pass over a chunk's messages, of every topic at once, copies each double (and each
packed vector's bytes) to its topic's row, at its field's columns.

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

from orchestrator.log.chunks import MESSAGE_HEAD, in_time_order
from orchestrator.log.protobuf_schemas import (
    FIXED32,
    FIXED64,
    LENGTH_DELIMITED,
    VARINT,
    as_numbers,
    double_fields,
    message_class,
)
from wdpr.jit import inline_kernel, kernel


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


@inline_kernel
def _decode_message(
    buf: np.ndarray,
    i: int,
    end: int,
    column_of: np.ndarray,
    size_of: np.ndarray,
    out_bytes: np.ndarray,
    base: int,
    counts: np.ndarray,
) -> bool:
    """The double fields of the message buf[i:end] copied into the doubles of ``out_bytes`` (a
    uint8 view of a float64 array; the wire's doubles are little-endian, as this machine's) at
    base + column: field number
    f's values at columns column_of[f] .. column_of[f] + size_of[f] - 1 (column_of[f] < 0: not
    a double field of the schema, skipped). False if it does not fit (a vector of another
    length, a known field of another wire type, bytes that are not protobuf)."""
    n_fields = column_of.shape[0]
    counts[:] = 0
    while i < end:
        key, i = _varint(buf, i, end)
        if i < 0:
            return False
        number, wire = key >> 3, key & 7
        known = 0 < number < n_fields and column_of[number] >= 0
        if wire == FIXED64:
            if i + 8 > end:
                return False
            if known:
                if counts[number] >= size_of[number]:
                    return False
                at = 8 * (base + column_of[number] + counts[number])
                out_bytes[at : at + 8] = buf[i : i + 8]
                counts[number] += 1
            i += 8
        elif wire == LENGTH_DELIMITED:
            length, i = _varint(buf, i, end)
            if i < 0 or i + length > end:
                return False
            if known:
                if length % 8 or counts[number] + length // 8 > size_of[number]:
                    return False
                at = 8 * (base + column_of[number] + counts[number])
                out_bytes[at : at + length] = buf[i : i + length]
                counts[number] += length // 8
            i += length
        elif wire == VARINT and not known:
            _, i = _varint(buf, i, end)
            if i < 0:
                return False
        elif wire == FIXED32 and not known:
            i += 4
        else:
            return False
    if i != end:
        return False
    # a vector must be whole; a scalar may be absent (0). (A loop: numba compiles no generator
    # passed to all().)
    for f in range(n_fields):  # noqa: SIM110
        if column_of[f] >= 0 and size_of[f] > 1 and counts[f] != size_of[f]:
            return False
    return True


@kernel
def decode_messages(
    buf: np.ndarray,
    starts: np.ndarray,
    lengths: np.ndarray,
    slots: np.ndarray,
    column_of: np.ndarray,
    size_of: np.ndarray,
    first: np.ndarray,
    widths: np.ndarray,
    out_bytes: np.ndarray,
    failed: np.ndarray,
) -> None:
    """The messages buf[start + 22 : start + length] of several topics in one pass: message m
    is of slot s = slots[m] (a topic; s < 0: not decoded here), and slot s's j-th message is the
    row of widths[s] doubles from double first[s] + j * widths[s] of ``out_bytes`` (a uint8 view
    of a zero-filled float64 array), laid out by column_of[s] and size_of[s] (see _decode_message).
    failed[s] is -1, or the first message of slot s that does not fit; the slot's later
    messages are then skipped."""
    counts = np.zeros(column_of.shape[1], dtype=np.int64)
    rows = np.zeros(column_of.shape[0], dtype=np.int64)
    for m in range(starts.shape[0]):
        s = slots[m]
        if s < 0 or failed[s] >= 0:
            continue
        base = first[s] + rows[s] * widths[s]
        rows[s] += 1
        if not _decode_message(
            buf,
            starts[m] + MESSAGE_HEAD,
            starts[m] + lengths[m],
            column_of[s],
            size_of[s],
            out_bytes,
            base,
            counts,
        ):
            failed[s] = m


class ProtobufTopic:
    """One protobuf channel's messages, chunk by chunk: decoded in bulk (by ProtobufChunks) while
    every message has the first one's vector lengths, else one by one by google.protobuf (see
    the module docstring)."""

    def __init__(self, schema_name: str, schema_data: bytes) -> None:
        self._class = message_class(schema_name, schema_data)
        self._doubles = double_fields(schema_name, schema_data)
        self.count = 0
        self.blocks: list[np.ndarray] = []
        # each chunk's (records, message starts, lengths, channel ids), and this topic's id
        self._sources: list[tuple[bytes, np.ndarray, np.ndarray, np.ndarray, int]] = []
        self._layout: list[tuple[str, int]] | None = None  # (field, size; 0 a scalar)
        self.column_of = self.size_of = np.zeros(0, dtype=np.int64)
        self.width = 0
        self.bulk = True

    def add(
        self,
        data: bytes,
        starts: np.ndarray,
        lengths: np.ndarray,
        ids: np.ndarray,
        channel_id: int,
        count: int,
    ) -> None:
        """A chunk's messages (those of ``ids`` equal to ``channel_id``, ``count`` of them), kept
        for a fallback; the layout from the first, if there is none yet."""
        self._sources.append((data, starts, lengths, ids, channel_id))
        self.count += count
        if self.bulk and self._layout is None:
            m = int(np.argmax(ids == channel_id))
            self.bulk = self._first(data, int(starts[m]), int(lengths[m]))

    def fall_back(self) -> None:
        """One message at a time by google.protobuf from now on."""
        self.bulk, self.blocks = False, []

    def _first(self, data: bytes, start: int, length: int) -> bool:
        """The layout from the first message; False (one by one from now) if it has a field
        that is not a double or a vector of doubles."""
        first = as_numbers(self._class.FromString(data[start + MESSAGE_HEAD : start + length]))
        if set(first) != set(self._doubles) or "t" not in first:
            return False
        self._layout = [(f, len(v) if isinstance(v, list) else 0) for f, v in first.items()]
        top = max(self._doubles.values()) + 1
        self.column_of = np.full(top, -1, dtype=np.int64)
        self.size_of = np.zeros(top, dtype=np.int64)
        column = 0
        for field, size in self._layout:
            number = self._doubles[field]
            self.column_of[number], self.size_of[number] = column, max(size, 1)
            column += max(size, 1)
        self.width = column
        return True

    def arrays(self) -> dict[str, np.ndarray]:
        if self.bulk and self._layout is not None:
            rows, out, col = np.concatenate(self.blocks), {}, 0
            for field, size in self._layout:
                out[field] = rows[:, col] if size == 0 else rows[:, col : col + size]
                col += max(size, 1)
        else:
            messages = []
            for data, starts, lengths, ids, channel_id in self._sources:
                mine = ids == channel_id
                messages += [
                    as_numbers(self._class.FromString(data[s + MESSAGE_HEAD : s + n]))
                    for s, n in zip(starts[mine].tolist(), lengths[mine].tolist(), strict=True)
                ]
            out = {k: np.array([m[k] for m in messages], dtype=float) for k in messages[0]}
        return in_time_order(out)


class ProtobufChunks:
    """The protobuf topics of a file, a chunk's messages of all of them decoded by one compiled
    pass (decode_messages: a 10 s log's 94 chunks in 94 calls, not one call a topic and chunk)."""

    def __init__(self) -> None:
        self._topics: dict[int, ProtobufTopic] = {}  # by channel id
        self._key: tuple = ()  # the bulk topics and layouts the tables below were made for
        self._slot_of = np.full(1 << 16, -1, dtype=np.int64)  # channel id -> slot
        self._order: list[ProtobufTopic] = []
        self._column_of = self._size_of = self._widths = np.zeros((0, 0), dtype=np.int64)

    def topic(self, channel_id: int, schema_name: str, schema_data: bytes) -> ProtobufTopic:
        self._topics[channel_id] = topic = ProtobufTopic(schema_name, schema_data)
        return topic

    def _tables(self) -> None:
        """The slots of the topics decoded in bulk now, made again when they change."""
        bulk = [(c, t) for c, t in self._topics.items() if t.bulk and t.width]
        key = tuple((c, t.width) for c, t in bulk)
        if key == self._key:
            return
        self._key, self._order = key, [t for _, t in bulk]
        self._slot_of[:] = -1
        n_fields = max((len(t.column_of) for t in self._order), default=0)
        self._column_of = np.full((len(bulk), n_fields), -1, dtype=np.int64)
        self._size_of = np.zeros((len(bulk), n_fields), dtype=np.int64)
        for s, (channel_id, t) in enumerate(bulk):
            self._slot_of[channel_id] = s
            self._column_of[s, : len(t.column_of)] = t.column_of
            self._size_of[s, : len(t.size_of)] = t.size_of
        self._widths = np.array([t.width for t in self._order], dtype=np.int64)

    def decode(
        self, buf: np.ndarray, starts: np.ndarray, lengths: np.ndarray, ids: np.ndarray
    ) -> None:
        """A chunk's messages (``ids``: each one's channel) of the topics still read in bulk."""
        self._tables()
        if not self._order:
            return
        slots = self._slot_of[ids]
        counts = np.bincount(slots + 1, minlength=len(self._order) + 1)[1:]
        sizes = counts * self._widths
        first = np.concatenate(([0], np.cumsum(sizes)[:-1]))
        out = np.zeros(int(sizes.sum()), dtype=np.float64)
        failed = np.full(len(self._order), -1, dtype=np.int64)
        decode_messages(
            buf,
            starts,
            lengths,
            slots,
            self._column_of,
            self._size_of,
            first,
            self._widths,
            out.view(np.uint8),
            failed,
        )
        for s, topic in enumerate(self._order):
            if failed[s] >= 0:
                topic.fall_back()
            elif counts[s]:
                block = out[first[s] : first[s] + sizes[s]]
                topic.blocks.append(block.reshape(int(counts[s]), int(self._widths[s])))
