"""Read a run's MCAP back into arrays: {topic: {"t": (n,), field: (n,) or (n, k)}}.

Protobuf or JSON messages (docs/log-format.md). In bulk, by the message indexes
(orchestrator.log.indexed) or chunk by chunk (orchestrator.log.scan), or, for a file neither
takes, through the `mcap` package's stream reader, message by message (``read_run_by_message``;
the three give the same arrays, tested). Either way a file cut short by a killed process still yields
every message of its completed chunks (``complete`` tells whether the file ended properly).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from mcap.records import Channel, Schema

# an MCAP file's first bytes (here, not in orchestrator.log.scan: checking a file's start does
# not start numba)
MAGIC = b"\x89MCAP0\r\n"


@dataclass
class RunData:
    topics: dict[str, dict[str, np.ndarray]]
    metadata: dict[str, dict[str, str]]
    attachments: dict[str, bytes]
    complete: bool
    # series computed from the topics once (orchestrator.report.metrics.derived_once), by name
    derived: dict[str, Any] = field(default_factory=dict)

    def reaches_s(self) -> float | None:
        """The last time any of the log's messages holds, or None if it has none."""
        times = [
            float(fields["t"][-1]) for fields in self.topics.values() if len(fields.get("t", ()))
        ]
        return max(times) if times else None

    def parameters(self, component: str) -> dict:
        return json.loads(self.metadata.get("parameters", {}).get(component, "{}"))


def check_mcap_file(path: Path) -> None:
    """A WdprError naming ``path`` if it is missing or does not start as an MCAP file."""
    from wdpr.errors import WdprError

    if Path(path).is_dir():
        raise WdprError(f"{path}: a folder, not a log file (a run's log is <folder>/run.mcap)")
    if not Path(path).is_file():
        raise WdprError(f"{path}: no such file")
    with open(path, "rb") as f:
        if f.read(len(MAGIC)) != MAGIC:
            raise WdprError(f"{path}: not an MCAP file (no MCAP magic at its start)")


def read_run(path: Path, skip_topics_prefix: str = "/foxglove") -> RunData:
    """The first of three readers that takes the file: by its message indexes in numpy
    (orchestrator.log.indexed, a protobuf log as this project writes it), chunk by chunk in
    compiled code (orchestrator.log.scan: JSON logs, logs cut short), message by message."""
    from orchestrator.log.indexed import read_indexed

    bulk = read_indexed(path, skip_topics_prefix)
    if bulk is None:
        from orchestrator.log.scan import read_topics

        bulk = read_topics(path, skip_topics_prefix)
    if bulk is not None:
        return RunData(*bulk)
    return read_run_by_message(path, skip_topics_prefix)


def read_run_by_message(path: Path, skip_topics_prefix: str = "/foxglove") -> RunData:
    """Through the `mcap` package's stream reader, a message at a time: JSON by orjson, protobuf
    by mcap-protobuf-support's decoder (google.protobuf, the classes from the channel's schema)."""
    import orjson
    from mcap.records import Attachment, Channel, Footer, Message, Metadata, Schema
    from mcap.stream_reader import StreamReader
    from mcap_protobuf.decoder import DecoderFactory

    from orchestrator.log.protobuf_schemas import as_numbers

    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    decoders: dict[int, Callable[[bytes], dict]] = {}
    protobuf = DecoderFactory()
    rows: dict[str, list[dict]] = {}
    metadata, attachments, complete = {}, {}, False

    def decoder(channel: Channel) -> Callable[[bytes], dict]:
        if channel.message_encoding == "protobuf":
            decode = protobuf.decoder_for("protobuf", schemas[channel.schema_id])
            if decode is None:
                raise ValueError(f"{channel.topic}: no protobuf schema")
            return lambda data: as_numbers(decode(data))
        return orjson.loads

    with open(path, "rb") as f:
        try:
            for record in StreamReader(f, skip_magic=False).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    channel = channels[record.channel_id]
                    if not channel.topic.startswith(skip_topics_prefix):
                        if record.channel_id not in decoders:
                            decoders[record.channel_id] = decoder(channel)
                        message = decoders[record.channel_id](record.data)
                        rows.setdefault(channel.topic, []).append(message)
                elif isinstance(record, Metadata):
                    metadata[record.name] = dict(record.metadata)
                elif isinstance(record, Attachment):
                    attachments[record.name] = record.data
                elif isinstance(record, Footer):
                    complete = True
        except Exception:
            complete = False
    topics = {}
    for topic, msgs in rows.items():
        msgs.sort(key=lambda m: m["t"])
        topics[topic] = {k: np.array([m[k] for m in msgs], dtype=float) for k in msgs[0]}
    return RunData(topics, metadata, attachments, complete)
