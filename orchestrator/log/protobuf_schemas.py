"""The run log's protobuf schemas (docs/log-format.md): one message a signal group, package
``wdpr``, proto3, made here as a FileDescriptorProto (field 1 ``t``, then each field in the
group's order from 2 on; a vector is a packed ``repeated double``, a scalar a ``double``).

A signal message has one byte layout: every field in field-number order, each written even
when it is zero (a proto3 parser takes an explicit default). So a message is a template of tag
and length bytes around the raw little-endian doubles of the row's columns: the recorder fills
it in compiled code (``orchestrator.log.message_records``) and the bulk reader cuts it back in
compiled code (``orchestrator.log.scan_protobuf``), while any protobuf reader (google.protobuf,
mcap-protobuf-support, the Foxglove app) reads it as the schema says. The schema record of a
channel is a serialized FileDescriptorSet, as MCAP's protobuf profile asks.
"""

from __future__ import annotations

import struct
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

PACKAGE = "wdpr"
VARINT, FIXED64, LENGTH_DELIMITED, FIXED32 = 0, 1, 2, 5  # protobuf wire types
STAMP_FIELD = 1  # t, s

if sys.byteorder != "little":  # the templates copy the doubles' bytes as they are in memory
    raise ImportError("the protobuf run log needs a little-endian machine")


def varint(value: int) -> bytes:
    """Protobuf's base-128 varint of a non-negative integer."""
    out = bytearray()
    while True:
        low = value & 0x7F
        value >>= 7
        if value:
            out.append(low | 0x80)
        else:
            out.append(low)
            return bytes(out)


def field_tag(number: int, wire_type: int) -> bytes:
    return varint(number << 3 | wire_type)


def message_name(topic: str) -> str:
    """The message of a topic: ``/controller/output`` -> ``ControllerOutput``."""
    return "".join(part[:1].upper() + part[1:] for part in topic.strip("/").split("/"))


@dataclass(frozen=True)
class SignalSchema:
    """A signal group's message: ``t`` and ``fields`` (name, size; size 0: a scalar)."""

    name: str  # full name, wdpr.<Message>
    data: bytes  # the FileDescriptorSet, serialized
    fields: tuple[tuple[str, int], ...]

    def heads(self) -> list[bytes]:
        """Each field's tag (and, for a vector, its length) before its doubles: ``t``'s first."""
        out = [field_tag(STAMP_FIELD, FIXED64)]
        for number, (_, size) in enumerate(self.fields, start=STAMP_FIELD + 1):
            if size:
                out.append(field_tag(number, LENGTH_DELIMITED) + varint(8 * size))
            else:
                out.append(field_tag(number, FIXED64))
        return out

    def template(
        self, stamp_column: int, columns: Mapping[str, Sequence[int]]
    ) -> list[bytes | int]:
        """The message as literal bytes and row columns (``message_records.Templates``): the
        stamp's column, then each field's columns (consecutive) behind its head."""
        heads = self.heads()
        parts: list[bytes | int] = [heads[0], stamp_column]
        for head, (name, size) in zip(heads[1:], self.fields, strict=True):
            cols = [int(c) for c in columns[name]]
            if len(cols) != max(size, 1):
                raise ValueError(
                    f"{self.name}.{name}: {len(cols)} columns for {max(size, 1)} values"
                )
            parts += [head, *cols]
        return parts

    def encode(self, t_s: float, values: Mapping[str, Any]) -> bytes:
        """One message, the same bytes as the recorder's template makes of the same numbers."""
        heads = self.heads()
        out = [heads[0], struct.pack("<d", t_s)]
        for head, (name, size) in zip(heads[1:], self.fields, strict=True):
            numbers = np.asarray(values[name], dtype="<f8").reshape(-1)
            if len(numbers) != max(size, 1):
                raise ValueError(f"{self.name}.{name}: {len(numbers)} values for {max(size, 1)}")
            out += [head, numbers.tobytes()]
        return b"".join(out)


def signal_schema(topic: str, fields: Mapping[str, int]) -> SignalSchema:
    """The schema of a topic's messages: ``t`` then ``fields`` (name -> size, 0 a scalar)."""
    name = message_name(topic)
    file = descriptor_pb2.FileDescriptorProto(
        name=f"{PACKAGE}/{name}.proto", package=PACKAGE, syntax="proto3"
    )
    message = file.message_type.add(name=name)
    double = descriptor_pb2.FieldDescriptorProto.TYPE_DOUBLE
    label = descriptor_pb2.FieldDescriptorProto
    message.field.add(name="t", number=STAMP_FIELD, type=double, label=label.LABEL_OPTIONAL)
    for number, (field, size) in enumerate(fields.items(), start=STAMP_FIELD + 1):
        message.field.add(
            name=field,
            number=number,
            type=double,
            label=label.LABEL_REPEATED if size else label.LABEL_OPTIONAL,
        )
    descriptors = descriptor_pb2.FileDescriptorSet(file=[file])
    return SignalSchema(f"{PACKAGE}.{name}", descriptors.SerializeToString(), tuple(fields.items()))


def message_class(schema_name: str, schema_data: bytes) -> Any:
    """The google.protobuf class of a message from its channel's schema (a FileDescriptorSet)."""
    pool = descriptor_pool.DescriptorPool()
    for file in descriptor_pb2.FileDescriptorSet.FromString(schema_data).file:
        pool.Add(file)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(schema_name))


def as_numbers(message: Any) -> dict[str, float | list[float]]:
    """A decoded signal message as the bulk reader's fields: each scalar a float, each vector
    a list (a vector's field is repeated in the schema, whatever its length)."""
    out: dict[str, float | list[float]] = {}
    for field in message.DESCRIPTOR.fields:
        value = getattr(message, field.name)
        out[field.name] = list(value) if field.is_repeated else float(value)
    return out


def double_fields(schema_name: str, schema_data: bytes) -> dict[str, int]:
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
