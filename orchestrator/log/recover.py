"""``wdpr-cosim recover RUN.mcap``: a log cut short (every process of the run killed, the machine
lost) rewritten as a complete MCAP file, with its summary and indexes, that every reader opens.

What is kept: every record of the file's completed chunks, as the `mcap` stream reader reads
them (schemas, channels, messages with their times and sequence numbers), its metadata and
attachments; the last, unfinished chunk is lost (at most a chunk of messages). The run's
outcome, which the master had no time to write, becomes "aborted", with the time the recovered
messages reach; a metadata record ``recovered`` says from what. The file is rewritten through
the `mcap` package's own writer; the cut original is kept beside it as ``<name>.cut``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from mcap.records import Attachment, Channel, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from orchestrator.log.reader import check_mcap_file


@dataclass
class Recovered:
    path: Path
    kept_as: Path | None  # the cut original (None if the log was complete: nothing done)
    messages: int
    covers_s: tuple[float, float] | None  # first and last message time


def _read_all(
    path: Path,
) -> tuple[
    dict[int, Schema], dict[int, Channel], list[Message], list[Metadata], list[Attachment], bool
]:
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    messages: list[Message] = []
    metadata: list[Metadata] = []
    attachments: list[Attachment] = []
    complete = False
    with open(path, "rb") as f:
        try:
            for record in StreamReader(f, skip_magic=False).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    messages.append(record)
                elif isinstance(record, Metadata):
                    metadata.append(record)
                elif isinstance(record, Attachment):
                    attachments.append(record)
                elif isinstance(record, Footer):
                    complete = True
        except Exception:
            complete = False
    return schemas, channels, messages, metadata, attachments, complete


def recover_log(path: Path) -> Recovered:
    path = Path(path)
    check_mcap_file(path)
    schemas, channels, messages, metadata, attachments, complete = _read_all(path)
    times = [m.log_time for m in messages]
    covers = (min(times) * 1e-9, max(times) * 1e-9) if times else None
    if complete:
        return Recovered(path, None, len(messages), covers)
    partial = path.with_name(path.name + ".recovering")
    with open(partial, "wb") as f:
        writer = Writer(f, compression=CompressionType.ZSTD)
        writer.start(profile="", library="wdpr-cosim recover")
        schema_ids = {
            sid: writer.register_schema(s.name, s.encoding, s.data) for sid, s in schemas.items()
        }
        channel_ids = {
            cid: writer.register_channel(
                c.topic, c.message_encoding, schema_ids.get(c.schema_id, 0), dict(c.metadata)
            )
            for cid, c in channels.items()
        }
        for m in messages:
            writer.add_message(
                channel_ids[m.channel_id], m.log_time, m.data, m.publish_time, m.sequence
            )
        for a in attachments:
            writer.add_attachment(a.create_time, a.log_time, a.name, a.media_type, a.data)
        names = {record.name for record in metadata}
        for record in metadata:
            writer.add_metadata(record.name, dict(record.metadata))
        reach = "no message" if covers is None else f"t = {covers[0]:.4f} .. {covers[1]:.4f} s"
        if "outcome" not in names:
            writer.add_metadata(
                "outcome",
                {"status": "aborted", "detail": f"the log was cut short ({reach} recovered)"},
            )
        writer.add_metadata(
            "recovered", {"from": path.name, "messages": str(len(messages)), "covers": reach}
        )
        writer.finish()
    kept = path.with_name(path.name + ".cut")
    os.replace(path, kept)
    os.replace(partial, path)
    return Recovered(path, kept, len(messages), covers)
