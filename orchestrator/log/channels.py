"""A run's channels in a log encoding, for the log (orchestrator.log.recorder) and the live view
(orchestrator.log.live_view) alike, so that the two serve the same schemas and bytes: a signal
group's schema and one message of it, and the 3D view's two messages of a pose."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import orjson

from orchestrator.log.foxglove import (
    FRAME_TRANSFORM_SCHEMA,
    SCENE_UPDATE_SCHEMA,
    TENSION_FULL_SCALE_N,
    ProtobufScene,
    SceneText,
    frame_transform,
)
from orchestrator.log.mcap_writer import LOG_ENCODINGS, OPTIONS, number_array_schema
from orchestrator.log.protobuf_schemas import SignalSchema, signal_schema
from orchestrator.log.scene_kernels import SCENE_VALUES, TRANSFORM_VALUES, frame_values
from wdpr.attitude import rotation_matrix
from wdpr.jit import specialized
from wdpr.kinematics import wire_vectors

if TYPE_CHECKING:
    from wdpr.geometry import Geometry

TRANSFORM_TOPIC, WIRES_TOPIC = "/foxglove/end_effector", "/foxglove/wires"


def check_encoding(encoding: str) -> None:
    if encoding not in LOG_ENCODINGS:
        raise ValueError(f"log encoding {encoding!r} is not one of {list(LOG_ENCODINGS)}")


@dataclass(frozen=True)
class ChannelSchema:
    """A channel's schema (name, data, encoding) and its messages' encoding, in the order
    ``RunLogger.channel`` takes them after the topic."""

    name: str
    data: bytes
    encoding: str
    message_encoding: str

    def fields(self) -> tuple[str, bytes, str, str]:
        return self.name, self.data, self.encoding, self.message_encoding


@dataclass(frozen=True)
class GroupChannel:
    """A signal group's channel: its schema, and (protobuf) the message layout of its schema."""

    schema: ChannelSchema
    protobuf: SignalSchema | None

    def encode(self, t_s: float, values: dict[str, Any]) -> bytes:
        """One message: ``t`` then the fields, as the recorder's templates write them (tested)."""
        if self.protobuf is not None:
            return self.protobuf.encode(t_s, values)
        return orjson.dumps({"t": t_s, **values}, option=OPTIONS)


def group_channel(topic: str, sizes: dict[str, int], encoding: str) -> GroupChannel:
    """The channel of a signal group with these fields (name -> size, 0 a scalar)."""
    check_encoding(encoding)
    if encoding == "protobuf":
        schema = signal_schema(topic, sizes)
        return GroupChannel(ChannelSchema(schema.name, schema.data, "protobuf", "protobuf"), schema)
    json_schema = number_array_schema(topic, sizes)
    return GroupChannel(
        ChannelSchema("wdpr" + topic.replace("/", "."), json_schema, "jsonschema", "json"), None
    )


class Scene3D:
    """The 3D view of a plant's geometry: the end effector's FrameTransform and the wires'
    SceneUpdate of a pose, in a log encoding (docs/log-format.md). Its kernels are loaded here,
    not at the first pose, and called through their compiled entry points (no dispatch: 0.6
    against 2.3 us a call)."""

    def __init__(self, geometry: Geometry, encoding: str) -> None:
        check_encoding(encoding)
        self._frame, self._platform = geometry.frame_points_m, geometry.platform_points_m
        self._wire_vectors = specialized(wire_vectors, self._frame, self._platform, np.zeros(6))
        self._rotation = specialized(rotation_matrix, 0.0, 0.0, 0.0)
        self._protobuf: ProtobufScene | None = None
        if encoding == "protobuf":
            self._protobuf = ProtobufScene(self._frame)
            # the frame's numbers in one compiled call (orchestrator.log.scene_kernels)
            self._transform_values = np.zeros(TRANSFORM_VALUES)
            self._scene_values = np.zeros((len(self._frame), SCENE_VALUES))
            self._scene_flat = self._scene_values.reshape(-1)
            self._frame_values = specialized(
                frame_values,
                self._frame,
                self._platform,
                np.zeros(6),
                np.zeros(len(self._frame)),
                TENSION_FULL_SCALE_N,
                self._transform_values,
                self._scene_values,
            )
            self.transform_schema = ChannelSchema(
                *self._protobuf.frame_transform_schema, "protobuf", "protobuf"
            )
            self.wires_schema = ChannelSchema(
                *self._protobuf.scene_update_schema, "protobuf", "protobuf"
            )
        else:
            self._text = SceneText(self._frame, OPTIONS)
            self.transform_schema = ChannelSchema(
                "foxglove.FrameTransform", FRAME_TRANSFORM_SCHEMA, "jsonschema", "json"
            )
            self.wires_schema = ChannelSchema(
                "foxglove.SceneUpdate", SCENE_UPDATE_SCHEMA, "jsonschema", "json"
            )

    def messages(
        self, t_s: float, pose: np.ndarray, tensions: np.ndarray
    ) -> tuple[bytes, bytes] | None:
        """(the FrameTransform, the SceneUpdate) at ``pose`` (6,) with the wires' ``tensions``,
        or None for a pose that is not finite (nothing to draw)."""
        if self._protobuf is not None:
            transform, scene = self._transform_values, self._scene_values
            if not self._frame_values(
                self._frame,
                self._platform,
                np.ascontiguousarray(pose, dtype=np.float64),
                np.ascontiguousarray(tensions, dtype=np.float64),
                TENSION_FULL_SCALE_N,
                transform,
                scene,
            ):
                return None
            protobuf = self._protobuf
            return protobuf.transform_of(t_s, transform), protobuf.scene_of(t_s, self._scene_flat)
        values = pose.tolist()
        if not all(map(math.isfinite, values)):
            return None
        r, _, _ = self._wire_vectors(self._frame, self._platform, pose)
        R = self._rotation(*values[3:])
        ends = pose[:3] + r
        return (
            orjson.dumps(frame_transform(t_s, pose, R), option=OPTIONS),
            self._text(t_s, ends, tensions),
        )
