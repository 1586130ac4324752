"""An MCAP run log that always finishes its file (a context manager), or, if the process is
killed, leaves every completed chunk readable (chunks are small and flushed as they fill).

JSON messages with JSON schemas; log time = simulation time in integer nanoseconds.

Messages go into the `mcap` library's Writer, which writes everything else (header, schemas,
channels, metadata, attachments, the summary with its chunk indexes). A logged run writes
seven messages a step, so two of the Writer's per-message costs are done here instead:

- ``write_many`` appends the Message record bytes (opcode, length, channel id, sequence 0, log
  and publish time, data) to the Writer's open chunk, a block of messages in one write, with the
  same message index entries and statistics. The Writer's ``add_message`` costs about 5 us a
  message in Python, most of it building a record object and writing each field through a
  small call; this costs about a quarter of that.
- ``close_chunk`` closes a full chunk as the Writer does (the Chunk record, then one MessageIndex
  record per channel, then a ChunkIndex for the summary), with each MessageIndex packed in one
  call instead of two calls per entry (3 us a row less), and zstd at level
  ZSTD_LEVEL instead of the Writer's fixed level 3.

With the zstd level set to 3, the file is byte for byte the one the Writer's ``add_message``
writes (tested). This needs three attributes of the Writer that are not public API (its chunk
builder, statistics and chunk indexes): with an mcap release without them, messages take the
public ``add_message`` and chunks the Writer's own compression.
"""

from __future__ import annotations

import itertools
import json
import struct
import zlib
from pathlib import Path
from typing import Any

import lz4.frame
import orjson
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.records import Chunk, ChunkIndex, MessageIndex
from mcap.writer import CompressionType, Writer

CHUNK_SIZE_BYTES = 256 * 1024
OPTIONS = orjson.OPT_SERIALIZE_NUMPY
_MESSAGE_OPCODE = 0x05
_MESSAGE_HEAD = struct.Struct("<BQHIQQ")  # opcode, record length, channel id, sequence, log time, publish time
_MESSAGE_FIXED_BYTES = 22  # the record length's share of the head: channel id, sequence, two times
_MESSAGE_INDEX_OPCODE = 0x07
_MESSAGE_INDEX_HEAD = struct.Struct("<BQHI")  # opcode, record length, channel id, byte length of the entries
ZSTD_LEVEL = 1  # on these logs 45 % faster than the Writer's level 3, and the files 9 % smaller (docs/log-format.md)


def number_array_schema(title: str, fields: dict[str, int]) -> bytes:
    """JSON schema of a message: 't' plus one array (length n) or number (n = 0) per field."""
    props: dict[str, Any] = {"t": {"type": "number", "description": "simulation time, s"}}
    for name, n in fields.items():
        props[name] = ({"type": "array", "items": {"type": "number"}, "minItems": n, "maxItems": n}
                       if n else {"type": "number"})
    return json.dumps({"title": title, "type": "object", "properties": props,
                       "required": ["t", *fields]}).encode()


def encoded(channel_id: int, t_s: float, message: dict) -> tuple[int, int, bytes]:
    """A message as :meth:`RunLogger.write_many` takes it: log time in integer ns, JSON text."""
    return channel_id, int(round(t_s * 1e9)), orjson.dumps(message, option=OPTIONS)


COMPRESSIONS = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4}  # of the chunks; see docs/log-format.md
DEFAULT_COMPRESSION = "zstd"  # the smaller files; lz4 writes faster


class RunLogger:
    def __init__(self, path: Path, metadata: dict[str, dict[str, str]], attachments: dict[str, tuple[str, bytes]],
                 compression: str = DEFAULT_COMPRESSION, zstd_level: int = ZSTD_LEVEL):
        if compression not in COMPRESSIONS:
            raise ValueError(f"log compression {compression!r} is not one of {sorted(COMPRESSIONS)}")
        self.path = Path(path)
        self._metadata, self._attachments, self._compression = metadata, attachments, COMPRESSIONS[compression]
        self._compression_name = compression
        # what the Writer calls for a chunk, but zstd at our level
        self._compress = zstandard.ZstdCompressor(level=zstd_level).compress if compression == "zstd" else lz4.frame.compress

    def __enter__(self) -> "RunLogger":
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "wb")
        self._writer = Writer(self._file, chunk_size=CHUNK_SIZE_BYTES, compression=self._compression)
        self._chunk = getattr(self._writer, "_Writer__chunk_builder", None)
        self._stats = getattr(self._writer, "_Writer__statistics", None)
        self._chunk_indexes = getattr(self._writer, "_Writer__chunk_indices", None)
        self.fast = self._chunk is not None and self._stats is not None and self._chunk_indexes is not None
        self._writer.start(profile="", library="wdpr-cosim")
        for name, (media_type, data) in self._attachments.items():
            self._writer.add_attachment(create_time=0, log_time=0, name=name, media_type=media_type, data=data)
        for name, values in self._metadata.items():
            self._writer.add_metadata(name, values)
        self._file.flush()
        return self

    def channel(self, topic: str, schema_name: str, schema: bytes) -> int:
        schema_id = self._writer.register_schema(name=schema_name, encoding="jsonschema", data=schema)
        return self._writer.register_channel(topic=topic, message_encoding="json", schema_id=schema_id)

    def write_many(self, messages: list[tuple[int, int, bytes]]) -> None:
        """(channel, log time in ns, JSON) messages in this order, publish time = log time: the
        records, index entries, statistics and chunk boundaries of the mcap Writer's
        ``add_message`` of each (tested), appended to its open chunk in one write per chunk."""
        if not self.fast:
            for channel_id, t_ns, data in messages:
                self._writer.add_message(channel_id=channel_id, log_time=t_ns, publish_time=t_ns, data=data)
            return
        stats, chunk, head, fixed = self._stats, self._chunk, _MESSAGE_HEAD, _MESSAGE_FIXED_BYTES
        counts, indices, records = stats.channel_message_counts, chunk.message_indices, chunk.record_writer
        offset, parts = records.count, []
        for channel_id, t_ns, data in messages:
            if stats.message_count == 0 or t_ns < stats.message_start_time:
                stats.message_start_time = t_ns
            if t_ns > stats.message_end_time:
                stats.message_end_time = t_ns
            if chunk.num_messages == 0 or t_ns < chunk.message_start_time:
                chunk.message_start_time = t_ns
            if t_ns > chunk.message_end_time:
                chunk.message_end_time = t_ns
            counts[channel_id] += 1
            stats.message_count += 1
            chunk.num_messages += 1
            index = indices.get(channel_id)
            if index is None:
                index = indices[channel_id] = MessageIndex(channel_id=channel_id, records=[])
            index.records.append((t_ns, offset))
            parts.append(head.pack(_MESSAGE_OPCODE, fixed + len(data), channel_id, 0, t_ns, t_ns))
            parts.append(data)
            offset += head.size + len(data)
            if offset > CHUNK_SIZE_BYTES:  # the Writer's own rule for a full chunk; the file is flushed with it
                records.write(b"".join(parts))
                self.close_chunk()
                offset, parts = records.count, []
        if parts:
            records.write(b"".join(parts))

    def close_chunk(self) -> None:
        """Write the open chunk, if it holds a message, as the Writer's own chunk finalisation
        does (records and index in the same order and layout), and flush the file."""
        if not self.fast:
            self._writer.flush()
            return
        chunk = self._chunk
        if chunk.num_messages:
            self._stats.chunk_count += 1
            data = chunk.end()
            compressed = self._compress(data)
            builder = RecordBuilder()
            Chunk(compression=self._compression_name, data=compressed, message_start_time=chunk.message_start_time,
                  message_end_time=chunk.message_end_time, uncompressed_crc=zlib.crc32(data),
                  uncompressed_size=len(data)).write(builder)
            record = builder.end()
            chunk_start = self._file.tell()
            self._file.write(record)
            index_start, parts, offsets, length = chunk_start + len(record), [], {}, 0
            for channel_id, index in chunk.message_indices.items():
                n = 16 * len(index.records)
                parts.append(_MESSAGE_INDEX_HEAD.pack(_MESSAGE_INDEX_OPCODE, 6 + n, channel_id, n))
                parts.append(struct.pack(f"<{n // 8}Q", *itertools.chain.from_iterable(index.records)))
                offsets[channel_id] = index_start + length
                length += _MESSAGE_INDEX_HEAD.size + n
            self._file.write(b"".join(parts))
            self._chunk_indexes.append(ChunkIndex(
                message_start_time=chunk.message_start_time, message_end_time=chunk.message_end_time,
                chunk_start_offset=chunk_start, chunk_length=len(record), message_index_offsets=offsets,
                message_index_length=length, compression=self._compression_name, compressed_size=len(compressed),
                uncompressed_size=len(data)))
            chunk.reset()
        self._file.flush()

    def metadata(self, name: str, values: dict[str, str]) -> None:
        self._writer.add_metadata(name, values)

    def __exit__(self, *exc) -> None:
        try:
            self.close_chunk()
            self._writer.finish()
        finally:
            self._file.close()
