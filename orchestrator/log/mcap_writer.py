"""An MCAP run log that always finishes its file (a context manager), or, if the process is
killed, leaves every completed chunk readable (chunks are small, and written and flushed as
they fill, by a thread of their own: compressing one overlaps filling the next).

Protobuf messages (or JSON ones) with their schemas; log time = simulation time in integer
nanoseconds.

Messages go into the `mcap` library's Writer, which writes everything else (header, schemas,
channels, metadata, attachments, the summary with its chunk indexes). A logged run writes
seven messages a step, so two of the Writer's per-message costs are done here instead:

- ``write_records`` appends Message records, already encoded (opcode, length, channel id,
  sequence 0, log and publish time, data; the Recorder assembles a block's in compiled code),
  to the Writer's open chunk in a few writes per chunk, with the same statistics and chunk
  boundaries, and keeps the chunk's message index as arrays. The Writer's ``add_message``
  costs about 5 us a message in Python, most of it building a record object and writing each
  field through a small call. ``write_many`` encodes (channel, time, data) messages for it.
- ``close_chunk`` closes a full chunk as the Writer does (the Chunk record, then one MessageIndex
  record per channel, then a ChunkIndex for the summary), each MessageIndex packed from those
  arrays, and zstd with ZSTD_PARAMETERS (by encoding) instead of the Writer's fixed level 3.

With the zstd level set to 3, the file is byte for byte the one the Writer's ``add_message``
writes (tested). This needs three attributes of the Writer that are not public API (its chunk
builder, statistics and chunk indexes): with an mcap release without them, messages take the
public ``add_message`` and chunks the Writer's own compression.
"""

from __future__ import annotations

import functools
import json
import struct
import zlib
from collections import deque
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import Any

import lz4.frame
import numpy as np
import orjson
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.records import Chunk, ChunkIndex
from mcap.writer import CompressionType, Writer

from orchestrator.log.message_records import (
    MESSAGE_FIXED_BYTES,
    MESSAGE_HEAD_BYTES,
    MESSAGE_INDEX_HEAD_BYTES,
    MESSAGE_OPCODE,
    message_index_records,
)

CHUNK_SIZE_BYTES = 256 * 1024
# closed chunks the chunk thread may still be writing (a killed writer loses them)
CHUNKS_IN_FLIGHT = 2
OPTIONS = orjson.OPT_SERIALIZE_NUMPY
# opcode, record length, channel id, sequence, log time, publish time
_MESSAGE_HEAD = struct.Struct("<BQHIQQ")
assert _MESSAGE_HEAD.size == MESSAGE_HEAD_BYTES
# zstd for our chunks, by message encoding (docs/log-format.md has the measurements), each in a
# window of one chunk (a chunk is compressed on its own). JSON: level 1 (on these logs 42 %
# faster than the Writer's level 3, and the files 9 % smaller), matching 7 bytes at least
# instead of its 6 and a 2^13-entry hash table instead of 2^14 (18 % faster again, the same
# size: what repeats in a chunk of JSON numbers is field names and leading digits). Protobuf:
# raw doubles, which no level compresses much (1.60 at level -1, 1.65 at 1, 1.68 at 3), so
# level -1 with a 2^12-entry table and matches of 6: 1.5 times level 1's speed for 3 % more
# bytes.
_WINDOW_LOG = (CHUNK_SIZE_BYTES - 1).bit_length()
ZSTD_PARAMETERS = {
    "json": zstandard.ZstdCompressionParameters.from_level(
        1, min_match=7, hash_log=13, window_log=_WINDOW_LOG
    ),
    "protobuf": zstandard.ZstdCompressionParameters.from_level(
        -3, min_match=5, hash_log=12, window_log=_WINDOW_LOG
    ),
}


def number_array_schema(title: str, fields: dict[str, int]) -> bytes:
    """JSON schema of a message: 't' plus one array (length n) or number (n = 0) per field."""
    props: dict[str, Any] = {"t": {"type": "number", "description": "simulation time, s"}}
    for name, n in fields.items():
        props[name] = (
            {"type": "array", "items": {"type": "number"}, "minItems": n, "maxItems": n}
            if n
            else {"type": "number"}
        )
    return json.dumps(
        {"title": title, "type": "object", "properties": props, "required": ["t", *fields]}
    ).encode()


def encoded(channel_id: int, t_s: float, message: dict) -> tuple[int, int, bytes]:
    """A message as :meth:`RunLogger.write_many` takes it: log time in integer ns, JSON text."""
    return channel_id, int(round(t_s * 1e9)), orjson.dumps(message, option=OPTIONS)


# of the chunks; see docs/log-format.md
COMPRESSIONS = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4}
# by message encoding (docs/log-format.md, "Compression"): protobuf's raw doubles compress little
# either way (a 10 s run: 1.47x in lz4, 1.54x in zstd), and lz4 writes them faster and reads them
# back several times faster; JSON's text compresses far better in zstd (3.2x against 1.8x)
DEFAULT_COMPRESSIONS = {"protobuf": "lz4", "json": "zstd"}
# lz4's level by message encoding: for protobuf, its "fast acceleration" 2 (python-lz4's level
# -1) instead of its default 1 (level 0). On the 94 chunks of a 10 s run (24.5 MB of records,
# paper-6dof and paper-6dof-honest, 2026-12-23, medians of 5 alternating passes): compressed in 43
# and 41 ms instead of 60 and 57, decompressed in 16-18 ms instead of 20, and 1.50x instead of
# 1.46x (protobuf's doubles and field keys; level -2 gave 1.40x). JSON's text (lz4 only if a
# scenario asks) keeps the default: it loses ratio there. Either way lz4 frames, which every MCAP
# reader decompresses as before.
LZ4_LEVELS = {"protobuf": -1, "json": 0}
# where a chunk's CRC is computed: on the chunk thread beside lz4, the writer's lighter half
# since level -1 (the writer alone 3.76 / 3.80 us a row against 3.88 / 3.92 with it in the
# writer's thread, paper-6dof / honest, medians of 8 alternating passes, 2026-12-23); in the
# writer's thread beside zstd, whose compression makes the chunk thread the slower half
CRC_ON_CHUNK_THREAD = {"zstd": False, "lz4": True}


def chunk_compression(compression: str | None, encoding: str) -> str:
    """The chunks' compression: ``compression``, or for None the ``encoding``'s default."""
    return DEFAULT_COMPRESSIONS[encoding] if compression is None else compression


# of the messages (orchestrator.log.recorder); see docs/log-format.md
LOG_ENCODINGS = ("protobuf", "json")
DEFAULT_ENCODING = "protobuf"  # faster both ways; JSON can be read by eye


class RunLogger:
    def __init__(
        self,
        path: Path,
        metadata: dict[str, dict[str, str]],
        attachments: dict[str, tuple[str, bytes]],
        compression: str | None = None,
        library_levels: bool = False,
        encoding: str = "protobuf",
    ) -> None:
        """compression: None for the ``encoding``'s default (DEFAULT_COMPRESSIONS);
        library_levels: the mcap Writer's own levels (zstd 3, lz4's default), for comparisons
        with its plain path; else ours for the encoding (ZSTD_PARAMETERS, LZ4_LEVELS)."""
        compression = chunk_compression(compression, encoding)
        if compression not in COMPRESSIONS:
            raise ValueError(
                f"log compression {compression!r} is not one of {sorted(COMPRESSIONS)}"
            )
        self.path = Path(path)
        self._metadata, self._attachments, self._compression = (
            metadata,
            attachments,
            COMPRESSIONS[compression],
        )
        self._compression_name = compression
        # what the Writer calls for a chunk, at our levels
        if compression == "zstd":
            self._compress = (
                zstandard.ZstdCompressor(level=3)
                if library_levels
                else zstandard.ZstdCompressor(compression_params=ZSTD_PARAMETERS[encoding])
            ).compress
        else:
            self._compress = functools.partial(
                lz4.frame.compress, compression_level=0 if library_levels else LZ4_LEVELS[encoding]
            )

    def __enter__(self) -> RunLogger:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "wb")
        self._writer = Writer(
            self._file, chunk_size=CHUNK_SIZE_BYTES, compression=self._compression
        )
        # the Writer's private state (mcap has no public API for it, nor types): the fast path
        # runs only when all three are there
        self._chunk: Any = getattr(self._writer, "_Writer__chunk_builder", None)
        self._stats: Any = getattr(self._writer, "_Writer__statistics", None)
        self._chunk_indexes: Any = getattr(self._writer, "_Writer__chunk_indices", None)
        self.fast = (
            self._chunk is not None and self._stats is not None and self._chunk_indexes is not None
        )
        # the open chunk's (channels, times, offsets)
        self._index: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        self._chunk_thread = ThreadPoolExecutor(max_workers=1, thread_name_prefix="mcap chunks")
        self._pending: deque[Future] = deque()  # chunks closed, being written
        one = np.zeros(1, dtype=np.int64)
        # loads its compiled kernel now, not when the first chunk closes
        self._message_indexes(0, one, one, one)
        self._writer.start(profile="", library="wdpr-cosim")
        for name, (media_type, data) in self._attachments.items():
            self._writer.add_attachment(
                create_time=0, log_time=0, name=name, media_type=media_type, data=data
            )
        for name, values in self._metadata.items():
            self._writer.add_metadata(name, values)
        self._file.flush()
        return self

    def channel(
        self,
        topic: str,
        schema_name: str,
        schema: bytes,
        schema_encoding: str = "jsonschema",
        message_encoding: str = "json",
    ) -> int:
        """A channel of this topic, its schema (protobuf: a FileDescriptorSet) registered."""
        schema_id = self._writer.register_schema(
            name=schema_name, encoding=schema_encoding, data=schema
        )
        return self._writer.register_channel(
            topic=topic, message_encoding=message_encoding, schema_id=schema_id
        )

    def write_many(self, messages: list[tuple[int, int, bytes]]) -> None:
        """(channel, log time in ns, JSON) messages in this order, publish time = log time: the
        records, index entries, statistics and chunk boundaries of the mcap Writer's
        ``add_message`` of each (tested)."""
        if not self.fast:
            for channel_id, t_ns, data in messages:
                self._writer.add_message(
                    channel_id=channel_id, log_time=t_ns, publish_time=t_ns, data=data
                )
            return
        if not messages:
            return
        head, fixed = _MESSAGE_HEAD, MESSAGE_FIXED_BYTES
        parts = [
            b
            for channel_id, t_ns, data in messages
            for b in (head.pack(MESSAGE_OPCODE, fixed + len(data), channel_id, 0, t_ns, t_ns), data)
        ]
        channels, times, sizes = (
            np.array(c, dtype=np.int64)
            for c in zip(*[(c, t, head.size + len(d)) for c, t, d in messages], strict=True)
        )
        self.write_records(
            np.frombuffer(b"".join(parts), dtype=np.uint8), channels, times, np.cumsum(sizes)
        )

    def write_records(
        self, records: np.ndarray, channels: np.ndarray, times_ns: np.ndarray, ends: np.ndarray
    ) -> None:
        """Message records already encoded, one after another in ``records`` (uint8; record i
        ends at ends[i]), of these channels and log times: appended to the open chunk, a few
        writes per chunk, with the index entries, statistics and chunk boundaries of the mcap
        Writer's ``add_message`` of each (a chunk closes after the message that takes it past
        CHUNK_SIZE_BYTES)."""
        n = len(ends)
        if n == 0:
            return
        if not self.fast:
            starts = np.concatenate(([0], ends[:-1]))
            for c, t, a, b in zip(
                channels.tolist(), times_ns.tolist(), starts.tolist(), ends.tolist(), strict=True
            ):
                self._writer.add_message(
                    channel_id=c,
                    log_time=t,
                    publish_time=t,
                    data=records[a + _MESSAGE_HEAD.size : b].tobytes(),
                )
            return
        stats, chunk = self._stats, self._chunk
        t_min, t_max = int(times_ns.min()), int(times_ns.max())
        stats.message_start_time = (
            t_min if stats.message_count == 0 else min(stats.message_start_time, t_min)
        )
        stats.message_end_time = max(stats.message_end_time, t_max)
        counts = np.bincount(channels)  # channel ids are small: faster than np.unique's sort
        for channel_id in np.flatnonzero(counts).tolist():
            stats.channel_message_counts[channel_id] += int(counts[channel_id])
        stats.message_count += n
        lo, start = 0, 0  # the first message of this chunk's share, and where its record starts
        while lo < n:
            room = CHUNK_SIZE_BYTES - chunk.count + start  # in positions of ``records``
            # the last message this chunk takes
            hi = max(lo, min(int(np.searchsorted(ends, room, side="right")), n - 1))
            times = times_ns[lo : hi + 1]
            t_min, t_max = int(times.min()), int(times.max())
            chunk.message_start_time = (
                t_min if chunk.num_messages == 0 else min(chunk.message_start_time, t_min)
            )
            chunk.message_end_time = max(chunk.message_end_time, t_max)
            chunk.num_messages += hi + 1 - lo
            offsets = chunk.count - start + np.concatenate(([start], ends[lo:hi]))
            self._index.append((channels[lo : hi + 1], times, offsets))
            chunk.record_writer.write(records[start : ends[hi]].data)
            if chunk.count > CHUNK_SIZE_BYTES:
                self.close_chunk()
            lo, start = hi + 1, int(ends[hi])

    @staticmethod
    def _message_indexes(
        index_start: int, channels: np.ndarray, times: np.ndarray, offsets: np.ndarray
    ) -> tuple[np.ndarray, dict[int, int]]:
        """A chunk's MessageIndex records, a channel's in the order of its first message in the
        chunk (as the Writer's), and where each begins in the file."""
        n_ids = int(channels.max()) + 1
        out = np.empty(MESSAGE_INDEX_HEAD_BYTES * n_ids + 16 * len(channels), dtype=np.uint8)
        order, starts = np.empty(n_ids, dtype=np.int64), np.empty(n_ids, dtype=np.int64)
        n = message_index_records(channels, times, offsets, out, order, starts)
        size = MESSAGE_INDEX_HEAD_BYTES * n + 16 * len(channels)
        return out[:size], dict(
            zip(order[:n].tolist(), (index_start + starts[:n]).tolist(), strict=True)
        )

    def close_chunk(self) -> None:
        """Close the open chunk, if it holds a message: the chunk thread compresses and writes
        it (``_write_chunk``), chunks in the order they were closed, while this thread fills the
        next one."""
        if not self.fast:
            self._writer.flush()
            return
        chunk = self._chunk
        if chunk.num_messages:
            self._stats.chunk_count += 1
            index = tuple(np.concatenate(a) for a in zip(*self._index, strict=True))
            data = chunk.end()
            # its CRC on the writer's lighter half: here beside zstd, on the chunk thread beside
            # lz4 (zlib.crc32 releases the GIL)
            crc = None if CRC_ON_CHUNK_THREAD[self._compression_name] else zlib.crc32(data)
            job = (data, crc, chunk.message_start_time, chunk.message_end_time, index)
            chunk.reset()
            self._index = []
            # the thread is behind: wait (and see its errors)
            while len(self._pending) >= CHUNKS_IN_FLIGHT:
                self._pending.popleft().result()
            self._pending.append(self._chunk_thread.submit(self._write_chunk, *job))

    def _write_chunk(
        self, data: bytes, crc: int | None, start_ns: int, end_ns: int, index: tuple
    ) -> None:
        """On the chunk thread: the Chunk record (its CRC computed here if ``crc`` is None), its
        MessageIndex records and its ChunkIndex, as the Writer's own chunk finalisation writes
        them; then the file is flushed."""
        compressed = self._compress(data)
        if crc is None:
            crc = zlib.crc32(data)
        builder = RecordBuilder()
        Chunk(
            compression=self._compression_name,
            data=compressed,
            message_start_time=start_ns,
            message_end_time=end_ns,
            uncompressed_crc=crc,
            uncompressed_size=len(data),
        ).write(builder)
        record = builder.end()
        chunk_start = self._file.tell()
        self._file.write(record)
        indexes, offsets = self._message_indexes(chunk_start + len(record), *index)
        self._file.write(indexes.data)
        self._chunk_indexes.append(
            ChunkIndex(
                message_start_time=start_ns,
                message_end_time=end_ns,
                chunk_start_offset=chunk_start,
                chunk_length=len(record),
                message_index_offsets=offsets,
                message_index_length=len(indexes),
                compression=self._compression_name,
                compressed_size=len(compressed),
                uncompressed_size=len(data),
            )
        )
        self._file.flush()

    def _drain(self) -> None:
        """Wait until every closed chunk is written (before the Writer writes to the file itself)."""
        while self._pending:
            self._pending.popleft().result()

    def metadata(self, name: str, values: dict[str, str]) -> None:
        self._drain()
        self._writer.add_metadata(name, values)

    def __exit__(self, *exc: BaseException | None) -> None:
        try:
            self.close_chunk()
            self._drain()
            self._writer.finish()
        finally:
            self._chunk_thread.shutdown(wait=True)
            self._file.close()
