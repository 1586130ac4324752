"""Read a protobuf run log's signal topics back through its message indexes, in numpy alone.

A chunked MCAP file says where each of its messages is: after every Chunk record, one
MessageIndex record a channel lists the offset of each of that channel's messages in the
chunk's records. This reader walks the file's top-level records in Python (a 10 s log has
about 1,100 of them), decompresses the chunks into one buffer (two threads: lz4 and zstd
release the GIL), and takes every topic's messages in a few numpy calls: a message record is
read where its index says it is, and a signal topic's messages, which the recorder writes with
one byte layout (orchestrator.log.protobuf_schemas), are gathered as rows of bytes and cut into
columns at the places its first message's fields sit. So a process that only reads a log, as
``wdpr-cosim report`` does, never starts numba (0.4-0.7 s on this machine; the compiled reader
of orchestrator.log.scan is faster once it has).

It takes a file only when it can prove the result is what a protobuf parser gives:

- the message indexes account for every byte of every chunk: the indexed message records and,
  between them, schema and channel records only (read here), so no message is left out;
- each indexed offset holds a Message record of the channel the index names;
- every message of a decoded topic has the first one's length and the first one's key and
  length bytes, where the first holds each of the schema's double fields once (a scalar as a
  fixed64, a repeated field packed), so every message is parsed the same way.

Anything else (a JSON log, a top-level Message record, a file cut short inside its indexes,
another layout) returns None and orchestrator.log.scan reads the file; either way the arrays
are those of google.protobuf message by message (tested).
"""

from __future__ import annotations

import struct
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from google.protobuf.descriptor import FieldDescriptor
from mcap.records import Attachment, Channel, Metadata

from orchestrator.log.chunks import (
    ATTACHMENT,
    CHANNEL,
    CHUNK,
    DECOMPRESSING_THREADS,
    FOOTER,
    MESSAGE,
    MESSAGE_HEAD,
    MESSAGE_INDEX,
    METADATA,
    RECORD_HEAD,
    SCHEMA,
    SchemasAndChannels,
    chunk_head,
    decompress,
    in_time_order,
    mcap_bytes,
    read_record,
)
from orchestrator.log.protobuf_schemas import FIXED64, LENGTH_DELIMITED, message_class
from orchestrator.log.reader import MAGIC

PAYLOAD_AT = RECORD_HEAD + MESSAGE_HEAD  # a message's data, from its record's opcode


@dataclass
class _File(SchemasAndChannels):
    """What the top-level walk found."""

    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    attachments: dict[str, bytes] = field(default_factory=dict)
    # each chunk's (content start, uncompressed size), and its (channel id, offsets) indexes
    chunks: list[tuple[int, int]] = field(default_factory=list)
    indexes: list[list[tuple[int, np.ndarray]]] = field(default_factory=list)
    complete: bool = False


class NotIndexed(ValueError):
    """The file is not one this reader takes (see the module docstring)."""


def read_indexed(path: str | Path, skip_topics_prefix: str) -> tuple[dict, dict, dict, bool] | None:
    """(topics, metadata, attachments, complete) of a protobuf run log, or None if this reader
    does not take the file (see the module docstring)."""
    data = mcap_bytes(path)
    if data is None:
        return None
    try:
        found = _walk(data)
        records, bases = _chunk_records(data, found.chunks)
        per_channel = _offsets(found.indexes, bases)
        _check_covered(records, per_channel, bases, found)
        topics = {}
        for channel_id in sorted(per_channel):
            channel = found.channels[channel_id]
            if channel.topic.startswith(skip_topics_prefix):
                continue
            topics[channel.topic] = _topic(records, per_channel[channel_id], channel, found)
    # any failure means only that this reader does not take the file: orchestrator.log.scan
    # reads it next, and raises or reports what is wrong with it
    except Exception:
        return None
    return topics, found.metadata, found.attachments, found.complete


def _walk(data: bytes) -> _File:
    """The file's top-level records, up to the last whole one."""
    found = _File()
    i, end = len(MAGIC), len(data)
    while i + RECORD_HEAD <= end:
        opcode = data[i]
        (length,) = struct.unpack_from("<Q", data, i + 1)
        start = i + RECORD_HEAD
        if start + length > end:
            found.complete = False  # cut short
            break
        if opcode == CHUNK:
            size, _, _, _ = chunk_head(data, start)
            found.chunks.append((start, size))
            found.indexes.append([])
        elif opcode == MESSAGE_INDEX:
            (channel_id,) = struct.unpack_from("<H", data, start)
            (entries_length,) = struct.unpack_from("<I", data, start + 2)
            entries = np.frombuffer(data, "<u8", count=entries_length // 8, offset=start + 6)
            found.indexes[-1].append((channel_id, entries[1::2]))  # IndexError: before a chunk
        elif opcode in (SCHEMA, CHANNEL):
            found.add(opcode, data, start, length)
        elif opcode == METADATA:
            record = read_record(Metadata, data, start, length)
            found.metadata[record.name] = dict(record.metadata)
        elif opcode == ATTACHMENT:
            record = read_record(Attachment, data, start, length)
            found.attachments[record.name] = record.data
        elif opcode == FOOTER:
            found.complete = True
        elif opcode == MESSAGE:
            raise NotIndexed("a message outside a chunk")
        i = start + length
    return found


def _chunk_records(data: bytes, chunks: list[tuple[int, int]]) -> tuple[np.ndarray, np.ndarray]:
    """Every chunk's records decompressed into one buffer, and where each chunk's begin in it
    (one more: the buffer's end)."""
    bases = np.zeros(len(chunks) + 1, dtype=np.int64)
    bases[1:] = np.cumsum([size for _, size in chunks])
    records = np.empty(int(bases[-1]), dtype=np.uint8)
    view = memoryview(data)

    def unpack(k: int) -> None:
        size, compression, body, stored = chunk_head(view, chunks[k][0])
        out = decompress(compression, view[body : body + stored], size)
        if len(out) != size:
            raise NotIndexed("a chunk of another size than its record says")
        records[bases[k] : bases[k + 1]] = np.frombuffer(out, dtype=np.uint8)

    with ThreadPoolExecutor(max_workers=DECOMPRESSING_THREADS) as pool:
        list(pool.map(unpack, range(len(chunks))))
    return records, bases


def _offsets(indexes: list[list[tuple[int, np.ndarray]]], bases: np.ndarray) -> dict:
    """Each channel's message records in the buffer, in file order: {channel id: starts}."""
    parts: dict[int, list[np.ndarray]] = {}
    for base, chunk in zip(bases.tolist(), indexes, strict=False):
        for channel_id, offsets in chunk:
            parts.setdefault(channel_id, []).append(offsets.astype(np.int64) + base)
    return {c: np.sort(np.concatenate(p)) for c, p in parts.items()}


def _u64_at(records: np.ndarray) -> np.ndarray:
    """A view whose element i is the little-endian u64 at byte i of ``records``."""
    return np.ndarray(shape=(max(len(records) - 7, 0),), dtype="<u8", buffer=records, strides=(1,))


def _check_covered(records: np.ndarray, per_channel: dict, bases: np.ndarray, found: _File) -> None:
    """NotIndexed unless the indexed messages and, between them, schema and channel records
    (added to ``found``) fill every chunk, each record inside its chunk."""
    starts = np.sort(np.concatenate([np.zeros(0, np.int64), *per_channel.values()]))
    u64 = _u64_at(records)
    if len(starts) and (
        starts[-1] + RECORD_HEAD > len(records) or np.any(records[starts] != MESSAGE)
    ):
        raise NotIndexed("an index entry that is not a message record")
    ends = starts + RECORD_HEAD + u64[starts + 1].astype(np.int64)
    for channel_id, at in per_channel.items():
        ids = records[at + RECORD_HEAD].astype(np.int64) | (
            records[at + RECORD_HEAD + 1].astype(np.int64) << 8
        )
        if np.any(ids != channel_id):
            raise NotIndexed(f"an index of channel {channel_id} names another channel's message")
    # the gaps between messages: the buffer's start, and after each message that the next
    # does not follow
    gap_from = np.concatenate(([0], ends))
    gap_to = np.concatenate((starts, [len(records)]))
    if np.any(gap_to < gap_from):
        raise NotIndexed("messages that overlap")
    walked = {len(records)}
    for a, b in zip(
        gap_from[gap_to > gap_from].tolist(), gap_to[gap_to > gap_from].tolist(), strict=True
    ):
        walked.update(_walk_gap(records, a, b, found))
    at = np.minimum(np.searchsorted(starts, bases), max(len(starts) - 1, 0))
    on_message = starts[at] == bases if len(starts) else np.zeros(len(bases), bool)
    if not set(bases[~on_message].tolist()) <= walked:
        raise NotIndexed("a record across two chunks")


def _walk_gap(records: np.ndarray, a: int, b: int, found: _File) -> list[int]:
    """The records in records[a:b], none a message, which must end at b: their starts."""
    data, starts = records.data, []
    while a < b:
        if a + RECORD_HEAD > b:
            raise NotIndexed("a record cut short")
        opcode = int(records[a])
        (length,) = struct.unpack_from("<Q", data, a + 1)
        if opcode == MESSAGE:
            raise NotIndexed("a message no index lists")
        if opcode in (SCHEMA, CHANNEL):
            found.add(opcode, data, a + RECORD_HEAD, length)
        starts.append(a)
        a += RECORD_HEAD + length
    if a != b:
        raise NotIndexed("a record cut short")
    return starts


def _varint(data: bytes, i: int) -> tuple[int, int]:
    value, shift = 0, 0
    while shift < 70:
        b = data[i]  # IndexError past the end
        value |= (b & 0x7F) << shift
        i += 1
        if b < 0x80:
            return value, i
        shift += 7
    raise NotIndexed("a varint of more than 10 bytes")


def _layout(payload: bytes, fields: dict[int, tuple[str, bool]]) -> tuple[dict, list[int]]:
    """{name: (byte, count; 0 a scalar)} of a message whose fields are ``fields`` (number ->
    (name, repeated)), each once, and the positions of its key and length bytes."""
    at: dict[str, tuple[int, int]] = {}
    structure: list[int] = []
    i = 0
    while i < len(payload):
        key_at = i
        key, i = _varint(payload, i)
        number, wire = key >> 3, key & 7
        if number not in fields or fields[number][0] in at:
            raise NotIndexed(f"field {number}: not a double of the schema, or twice")
        name, repeated = fields[number]
        if wire == FIXED64 and not repeated:
            count = 0
        elif wire == LENGTH_DELIMITED and repeated:
            length, i = _varint(payload, i)
            if length % 8:
                raise NotIndexed(f"field {number}: {length} bytes, not doubles")
            count = length // 8
        else:
            raise NotIndexed(f"field {number}: wire type {wire}")
        structure += range(key_at, i)
        at[name] = (i, count)
        i += 8 * max(count, 1)
    if i != len(payload) or len(at) != len(fields):
        raise NotIndexed("a message without every field of its schema")
    return at, structure


def _topic(records: np.ndarray, starts: np.ndarray, channel: Channel, found: _File) -> dict:
    """A signal topic's arrays: {"t": (n,), field: (n,) or (n, k)}, in time order."""
    if channel.message_encoding != "protobuf":
        raise NotIndexed(f"message encoding {channel.message_encoding!r}")
    schema = found.schemas[channel.schema_id]
    descriptor = message_class(schema.name, schema.data).DESCRIPTOR
    if not descriptor.fields or any(
        f.type != FieldDescriptor.TYPE_DOUBLE for f in descriptor.fields
    ):
        raise NotIndexed(f"{channel.topic}: a field that is not a double")
    fields = {f.number: (f.name, f.is_repeated) for f in descriptor.fields}
    lengths = _u64_at(records)[starts + 1].astype(np.int64) - MESSAGE_HEAD
    size = int(lengths[0])
    if np.any(lengths != size) or size <= 0:
        raise NotIndexed(f"{channel.topic}: messages of several lengths")
    first = records[starts[0] + PAYLOAD_AT : starts[0] + PAYLOAD_AT + size].tobytes()
    at, structure = _layout(first, fields)
    rows = (
        np.ndarray(
            shape=(len(records) - size + 1,),
            dtype=np.dtype((np.void, size)),
            buffer=records,
            strides=(1,),
        )[starts + PAYLOAD_AT]
        .view(np.uint8)
        .reshape(len(starts), size)
    )
    if structure and np.any(rows[:, structure] != np.frombuffer(first, np.uint8)[structure]):
        raise NotIndexed(f"{channel.topic}: messages of several layouts")
    out = {}
    for f in descriptor.fields:
        byte, count = at[f.name]
        values = rows[:, byte : byte + 8 * max(count, 1)].view("<f8")
        out[f.name] = values[:, 0] if count == 0 else values
    return in_time_order(out)
