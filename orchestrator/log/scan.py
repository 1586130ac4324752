"""Read a run log's signal topics back in bulk: chunk by chunk, not message by message. The
second of read_run's readers: JSON logs, protobuf logs cut short inside their message indexes,
and any file orchestrator.log.indexed does not take (that one starts no numba).

The `mcap` package's readers parse every record in Python: a 10 s run logged at every 0.5 ms
step is 140,000 messages and as many message-index entries, 6 of the 10 s that `wdpr-cosim
report` took, and orjson 1.6 s more at one call a message. Here compiled code cuts the file,
and each chunk once decompressed, into records (:func:`scan_records`), and turns a topic's
messages into one text of their numbers, keys and brackets dropped (:func:`strip_messages`),
which numpy parses in one call (``np.fromstring``, the C library's strtod: the same doubles as
orjson's text read back by Python). The numbers are cut into fields by the layout of the
topic's first message. A message with another layout makes its topic fall back to one orjson
call a message, and a file that is not MCAP as this project writes it (no magic, a record that
cannot be read) returns None, so that the message-by-message reader takes over; either way the
arrays are what that reader gives (tested field by field). What no library does here, and a
loop over bytes that only compiled code runs fast: written by hand.

The few records that are not messages (channels, metadata, attachments, the footer) are read
by the `mcap` package's own record classes. A file cut short is read up to its last whole
top-level record, as the stream reader does.
"""

from __future__ import annotations

import struct
import warnings
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import orjson
from google.protobuf.message import DecodeError
from mcap.records import Attachment, Metadata

from orchestrator.log.chunks import (
    ATTACHMENT,
    CHANNEL,
    CHUNK,
    DECOMPRESSING_THREADS,
    FOOTER,
    MESSAGE,
    MESSAGE_HEAD,
    METADATA,
    RECORD_HEAD,
    SCHEMA,
    SchemasAndChannels,
    decompress_chunk,
    in_time_order,
    mcap_bytes,
    read_record,
)
from orchestrator.log.reader import MAGIC
from orchestrator.log.scan_protobuf import ProtobufChunks, ProtobufTopic
from wdpr.jit import kernel


@kernel
def scan_records(
    buf: np.ndarray,
    opcodes: np.ndarray,
    starts: np.ndarray,
    lengths: np.ndarray,
    status: np.ndarray,
) -> int:
    """Cut ``buf`` into records: each one's opcode, content start and length; returns how many.
    status[0] = 1 if the last one runs past the end (a file cut short), else 0. The arrays need
    room for len(buf) // 9 + 1 records."""
    n, i, end = 0, 0, buf.shape[0]
    status[0] = 0
    while i + RECORD_HEAD <= end:
        length = 0
        for b in range(8):
            length |= int(buf[i + 1 + b]) << (8 * b)
        if length < 0 or i + RECORD_HEAD + length > end:
            status[0] = 1
            return n
        opcodes[n], starts[n], lengths[n] = buf[i], i + RECORD_HEAD, length
        n += 1
        i += RECORD_HEAD + length
    return n


@kernel
def strip_messages(
    buf: np.ndarray, starts: np.ndarray, lengths: np.ndarray, out: np.ndarray
) -> int:
    """The numbers of the JSON messages buf[start + 22 : start + length] as one comma-separated
    text in ``out`` (keys, brackets and braces dropped, null as nan); returns its length."""
    k = 0
    for m in range(starts.shape[0]):
        if m > 0:
            out[k] = 44  # ,
            k += 1
        i, end = starts[m] + MESSAGE_HEAD, starts[m] + lengths[m]
        while i < end:
            c = buf[i]
            if c == 34:  # a key: skip to its closing quote and the colon after it
                i += 1
                while i < end and buf[i] != 34:
                    i += 1
                i += 2
                continue
            if c == 123 or c == 125 or c == 91 or c == 93:  # { } [ ]
                i += 1
                continue
            if c == 110:  # null -> nan
                out[k], out[k + 1], out[k + 2] = 110, 97, 110
                k += 3
                i += 4
                continue
            out[k] = c
            k += 1
            i += 1
    return k


def _records(buf: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
    room = len(buf) // RECORD_HEAD + 1
    opcodes, starts, lengths = (
        np.empty(room, np.uint8),
        np.empty(room, np.int64),
        np.empty(room, np.int64),
    )
    status = np.zeros(1, np.int64)
    n = scan_records(buf, opcodes, starts, lengths, status)
    return opcodes[:n], starts[:n], lengths[:n], bool(status[0])


def _layout(first: dict) -> list[tuple[str, int]] | None:
    """(field, size) of a message's numbers in order (size 0: a scalar), or None if not all numbers."""

    def number(v: object) -> bool:
        return v is None or (isinstance(v, (int, float)) and not isinstance(v, bool))

    out = []
    for key, value in first.items():
        if isinstance(value, list) and all(number(v) for v in value):
            out.append((key, len(value)))
        elif number(value):
            out.append((key, 0))
        else:
            return None
    return out


class _JsonTopic:
    """One JSON channel's messages: stripped number texts per chunk, and the raw messages for a
    fallback."""

    def __init__(self) -> None:
        self.texts: list[bytes] = []
        # (records, starts, lengths), for a fallback
        self.sources: list[tuple[bytes, np.ndarray, np.ndarray]] = []
        self.count = 0
        self.layout: list[tuple[str, int]] | None = None
        self.first: dict | None = None

    def add(self, data: bytes, buf: np.ndarray, starts: np.ndarray, lengths: np.ndarray) -> None:
        if self.first is None:
            s = int(starts[0])
            self.first = orjson.loads(data[s + MESSAGE_HEAD : s + int(lengths[0])])
            self.layout = _layout(self.first)
        self.sources.append((data, starts, lengths))
        out = np.empty(int(lengths.sum()) + len(starts), np.uint8)
        self.texts.append(out[: strip_messages(buf, starts, lengths, out)].tobytes())
        self.count += len(starts)

    def arrays(self) -> dict[str, np.ndarray]:
        if self.layout is not None:
            width = sum(max(size, 1) for _, size in self.layout)
            try:
                # text numpy cannot parse to its end (a warning before
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")  # numpy 2.4, an error since): another layout
                    numbers = np.fromstring(b",".join(self.texts), dtype=np.float64, sep=",")
            except ValueError:
                numbers = np.zeros(0)
            if numbers.size == width * self.count:
                rows, out, col = numbers.reshape(self.count, width), {}, 0
                for key, size in self.layout:
                    out[key] = rows[:, col] if size == 0 else rows[:, col : col + size]
                    col += max(size, 1)
                return in_time_order(out)
        msgs = sorted(
            (
                orjson.loads(data[s + MESSAGE_HEAD : s + n])
                for data, starts, lengths in self.sources
                for s, n in zip(starts.tolist(), lengths.tolist(), strict=True)
            ),
            key=lambda m: m["t"],
        )  # another layout
        return {k: np.array([m[k] for m in msgs], dtype=float) for k in msgs[0]}


def read_topics(path: str | Path, skip_topics_prefix: str) -> tuple[dict, dict, dict, bool] | None:
    """(topics, metadata, attachments, complete) of an MCAP file, or None if it is not one this
    reader can read in bulk (see the module docstring)."""
    data = mcap_bytes(path)
    if data is None:
        return None
    top = np.frombuffer(data, dtype=np.uint8)[len(MAGIC) :]
    opcodes, starts, lengths, cut = _records(top)
    starts = starts + len(MAGIC)
    known = _Known(skip_topics_prefix)
    metadata, attachments, complete = {}, {}, False
    try:
        # every chunk decompressed by two threads while this one reads them in order
        # (zstd and lz4 release the GIL): a 10 s log's 90 chunks in 40 % less time
        view = memoryview(data)
        with ThreadPoolExecutor(max_workers=DECOMPRESSING_THREADS) as pool:
            chunks = iter(
                [
                    pool.submit(decompress_chunk, view, start)
                    for opcode, start in zip(opcodes.tolist(), starts.tolist(), strict=True)
                    if opcode == CHUNK
                ]
            )
        for opcode, start, length in zip(
            opcodes.tolist(), starts.tolist(), lengths.tolist(), strict=True
        ):
            if opcode == CHUNK:
                _add_records(next(chunks).result(), known)
            elif opcode in (SCHEMA, CHANNEL):
                known.add(opcode, data, start, length)
            elif opcode == MESSAGE:
                _add_records(data[start - RECORD_HEAD : start + length], known)
            elif opcode == METADATA:
                record = read_record(Metadata, data, start, length)
                metadata[record.name] = dict(record.metadata)
            elif opcode == ATTACHMENT:
                record = read_record(Attachment, data, start, length)
                attachments[record.name] = record.data
            elif opcode == FOOTER:
                complete = not cut
        topics = {}
        for channel_id in sorted(known.found):
            channel = known.channels.get(channel_id)
            if channel is not None and known.found[channel_id].count:
                topics[channel.topic] = known.found[channel_id].arrays()
    except (
        ValueError,
        KeyError,
        struct.error,
        UnicodeDecodeError,
        orjson.JSONDecodeError,
        IndexError,
        DecodeError,
    ):
        return None  # not as this project writes it: the message-by-message reader decides
    return topics, metadata, attachments, complete


class _Known(SchemasAndChannels):
    """The schemas and channels read so far, and the messages of each channel whose topic does
    not start with ``skip_prefix``."""

    def __init__(self, skip_prefix: str) -> None:
        super().__init__()
        self.found: dict[int, _JsonTopic | ProtobufTopic] = {}
        self.protobuf = ProtobufChunks()
        self.skip_prefix = skip_prefix

    def topic(self, channel_id: int) -> _JsonTopic | ProtobufTopic | None:
        """Where a channel's messages go; None for a channel that is skipped."""
        if channel_id not in self.found:
            channel = self.channels[channel_id]  # a message before its channel: KeyError
            if channel.topic.startswith(self.skip_prefix):
                return None
            if channel.message_encoding == "json":
                self.found[channel_id] = _JsonTopic()
            elif channel.message_encoding == "protobuf":
                schema = self.schemas[channel.schema_id]
                self.found[channel_id] = self.protobuf.topic(channel_id, schema.name, schema.data)
            else:
                raise ValueError(f"message encoding {channel.message_encoding!r}")
        return self.found[channel_id]


def _add_records(data: bytes, known: _Known) -> None:
    """The schemas, channels and messages of a run of records (a decompressed chunk, or one
    record)."""
    buf = np.frombuffer(data, dtype=np.uint8)
    opcodes, starts, lengths, cut = _records(buf)
    if cut:
        raise ValueError("a chunk record runs past the chunk's end")
    for i in np.flatnonzero((opcodes == SCHEMA) | (opcodes == CHANNEL)).tolist():
        known.add(int(opcodes[i]), data, int(starts[i]), int(lengths[i]))
    messages = opcodes == MESSAGE
    m_starts, m_lengths = starts[messages], lengths[messages]
    ids = buf[m_starts].astype(np.int64) | (buf[m_starts + 1].astype(np.int64) << 8)
    per_channel = np.bincount(ids)
    for channel_id in np.flatnonzero(per_channel).tolist():
        topic = known.topic(channel_id)
        if isinstance(topic, ProtobufTopic):
            topic.add(data, m_starts, m_lengths, ids, channel_id, int(per_channel[channel_id]))
        elif topic is not None:
            picked = ids == channel_id
            topic.add(data, buf, m_starts[picked], m_lengths[picked])
    known.protobuf.decode(buf, m_starts, m_lengths, ids)
