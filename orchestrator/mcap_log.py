"""An MCAP run log that always finishes its file (a context manager), or, if the process is
killed, leaves every completed chunk readable (chunks are small and flushed as they fill).

JSON messages with JSON schemas; log time = simulation time in integer nanoseconds.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import orjson
from mcap.writer import CompressionType, Writer

CHUNK_SIZE_BYTES = 256 * 1024
FLUSH_EVERY_MESSAGES = 2000
OPTIONS = orjson.OPT_SERIALIZE_NUMPY


def number_array_schema(title: str, fields: dict[str, int]) -> bytes:
    """JSON schema of a message: 't' plus one array (length n) or number (n = 0) per field."""
    props: dict[str, Any] = {"t": {"type": "number", "description": "simulation time, s"}}
    for name, n in fields.items():
        props[name] = ({"type": "array", "items": {"type": "number"}, "minItems": n, "maxItems": n}
                       if n else {"type": "number"})
    return json.dumps({"title": title, "type": "object", "properties": props,
                       "required": ["t", *fields]}).encode()


class RunLogger:
    def __init__(self, path: Path, metadata: dict[str, dict[str, str]], attachments: dict[str, tuple[str, bytes]]):
        self.path = Path(path)
        self._metadata, self._attachments = metadata, attachments
        self._messages = 0

    def __enter__(self) -> "RunLogger":
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "wb")
        self._writer = Writer(self._file, chunk_size=CHUNK_SIZE_BYTES, compression=CompressionType.ZSTD)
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

    def write(self, channel_id: int, t_s: float, message: dict) -> None:
        t_ns = int(round(t_s * 1e9))
        self._writer.add_message(channel_id=channel_id, log_time=t_ns, publish_time=t_ns,
                                 data=orjson.dumps(message, option=OPTIONS))
        self._messages += 1
        if self._messages % FLUSH_EVERY_MESSAGES == 0:
            self._file.flush()  # what the writer has chunked reaches the OS: a kill loses one chunk at most

    def metadata(self, name: str, values: dict[str, str]) -> None:
        self._writer.add_metadata(name, values)

    def __exit__(self, *exc) -> None:
        try:
            self._writer.finish()
        finally:
            self._file.close()
