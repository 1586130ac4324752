"""What both bulk readers of a run log (orchestrator.log.indexed, orchestrator.log.scan) need
of MCAP's records: the file's bytes, the opcodes and head sizes, the schemas and channels read
so far, a Chunk record's records decompressed, and a topic's arrays in time order. No compiled
code here: a module that imports this one does not start numba."""

from __future__ import annotations

import io
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from mcap.data_stream import ReadDataStream
from mcap.records import Channel, Schema

from orchestrator.log.reader import MAGIC

FOOTER, SCHEMA, CHANNEL, MESSAGE = 0x02, 0x03, 0x04, 0x05
CHUNK, MESSAGE_INDEX, ATTACHMENT, METADATA = 0x06, 0x07, 0x09, 0x0C
MESSAGE_HEAD = 2 + 4 + 8 + 8  # channel id, sequence, log time, publish time
RECORD_HEAD = 9  # opcode, u64 length
DECOMPRESSING_THREADS = 2  # chunks decompressed at once (zstd and lz4 release the GIL)


def mcap_bytes(path: str | Path) -> bytes | None:
    """The whole file, or None if it does not start with MCAP's magic."""
    with open(path, "rb") as f:
        data = f.read()
    return data if data.startswith(MAGIC) else None


def read_record(cls: Any, data: bytes | memoryview, start: int, length: int) -> Any:
    """The record of class ``cls`` (an `mcap.records` class) whose content is
    data[start : start + length], read by the `mcap` package."""
    return cls.read(ReadDataStream(io.BytesIO(bytes(data[start : start + length]))))


@dataclass
class SchemasAndChannels:
    """The Schema and Channel records read so far, by id."""

    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)

    def add(self, opcode: int, data: bytes | memoryview, start: int, length: int) -> None:
        """A Schema or Channel record."""
        if opcode == SCHEMA:
            schema = read_record(Schema, data, start, length)
            self.schemas[schema.id] = schema
        else:
            channel = read_record(Channel, data, start, length)
            self.channels[channel.id] = channel


def chunk_head(data: bytes | memoryview, start: int) -> tuple[int, str, int, int]:
    """(records' uncompressed size, compression, where the records start, their stored length)
    of the Chunk record whose content starts at ``start``."""
    _, _, size, _, name_length = struct.unpack_from("<QQQII", data, start)
    compression = bytes(data[start + 32 : start + 32 + name_length]).decode()
    (records_length,) = struct.unpack_from("<Q", data, start + 32 + name_length)
    return size, compression, start + 40 + name_length, records_length


def decompress_chunk(data: memoryview, start: int) -> bytes:
    """The records of the Chunk record whose content starts at ``start``."""
    size, compression, body, records_length = chunk_head(data, start)
    return decompress(compression, data[body : body + records_length], size)


def decompress(compression: str, data: bytes | memoryview, size: int) -> bytes:
    """A chunk's records: ``size`` bytes once decompressed (zstd and lz4 release the GIL)."""
    if compression == "":
        return bytes(data)
    if compression == "zstd":
        import zstandard

        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    if compression == "lz4":
        import lz4.frame

        return lz4.frame.decompress(data)
    raise ValueError(f"chunk compression {compression!r}")


def in_time_order(fields: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """A topic's fields sorted by ``t`` (stable), each a contiguous array; a topic already in
    time order, as a log's are, is not sorted."""
    t = fields["t"]
    if np.all(t[1:] >= t[:-1]):
        return {k: np.ascontiguousarray(v) for k, v in fields.items()}
    order = np.argsort(t, kind="stable")
    return {k: np.ascontiguousarray(v[order]) for k, v in fields.items()}
