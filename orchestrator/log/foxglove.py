"""Foxglove's well-known message shapes, as JSON and as protobuf (foxglove-schemas-protobuf),
so a run can be watched in its 3D panel: ``foxglove.FrameTransform`` for the end effector and
``foxglove.SceneUpdate`` for the wires (coloured by tension: blue slack -> red at
TENSION_FULL_SCALE_N) and the frame points."""

from __future__ import annotations

import json
from typing import Any

import numpy as np
import orjson

from orchestrator.log.protobuf_schemas import LENGTH_DELIMITED, VARINT, field_tag, varint
from orchestrator.log.scene_kernels import (
    SCENE_VALUES,
    TRANSFORM_VALUES,
    fill_doubles,
    quaternion_xyzw,
    tension_shares,
)

TENSION_FULL_SCALE_N = 100.0
WIRE_THICKNESS_PX = 3.0
FRAME_POINT_SIZE_M = 0.02


def _time(t_s: float) -> dict:
    ns = int(round(t_s * 1e9))
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def _vec3(name: str) -> dict:
    return {"type": "object", "title": name, "properties": {k: {"type": "number"} for k in "xyz"}}


_TIME = {"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}}
FRAME_TRANSFORM_SCHEMA = json.dumps(
    {
        "title": "foxglove.FrameTransform",
        "type": "object",
        "properties": {
            "timestamp": _TIME,
            "parent_frame_id": {"type": "string"},
            "child_frame_id": {"type": "string"},
            "translation": _vec3("foxglove.Vector3"),
            "rotation": {"type": "object", "properties": {k: {"type": "number"} for k in "xyzw"}},
        },
    }
).encode()
SCENE_UPDATE_SCHEMA = json.dumps(
    {
        "title": "foxglove.SceneUpdate",
        "type": "object",
        "properties": {
            "deletions": {"type": "array"},
            "entities": {"type": "array", "items": {"type": "object"}},
        },
    }
).encode()


def quaternion(R: np.ndarray) -> dict:
    """Unit quaternion {x, y, z, w} of a rotation matrix (Shepperd's method:
    orchestrator.log.scene_kernels.quaternion_xyzw)."""
    x, y, z, w = quaternion_xyzw(np.ascontiguousarray(R, dtype=np.float64))
    return {"x": float(x), "y": float(y), "z": float(z), "w": float(w)}


def frame_transform(t_s: float, pose: np.ndarray, R: np.ndarray) -> dict:
    return {
        "timestamp": _time(t_s),
        "parent_frame_id": "world",
        "child_frame_id": "end_effector",
        "translation": {"x": float(pose[0]), "y": float(pose[1]), "z": float(pose[2])},
        "rotation": quaternion(R),
    }


_ORIGIN_POSE = {
    "position": {"x": 0.0, "y": 0.0, "z": 0.0},
    "orientation": {"x": 0, "y": 0, "z": 0, "w": 1},
}
_SPHERE_SIZE = {"x": FRAME_POINT_SIZE_M, "y": FRAME_POINT_SIZE_M, "z": FRAME_POINT_SIZE_M}
_SPHERE_COLOUR = {"r": 0.8, "g": 0.8, "b": 0.8, "a": 1.0}


def _xyz(v: list[float]) -> dict:
    return {"x": v[0], "y": v[1], "z": v[2]}


def _scene(timestamp: dict, frame: list, attachments: list, red: list, blue: list) -> dict:
    lines = [
        {
            "type": 0,
            "pose": _ORIGIN_POSE,
            "thickness": WIRE_THICKNESS_PX,
            "scale_invariant": True,
            "points": [_xyz(b), _xyz(a)],
            "color": {"r": r, "g": 0.2, "b": bl, "a": 1.0},
            "colors": [],
            "indices": [],
        }
        for b, a, r, bl in zip(frame, attachments, red, blue, strict=True)
    ]
    spheres = [
        {
            "pose": {"position": _xyz(b), "orientation": _ORIGIN_POSE["orientation"]},
            "size": _SPHERE_SIZE,
            "color": _SPHERE_COLOUR,
        }
        for b in frame
    ]
    return {
        "deletions": [],
        "entities": [
            {
                "timestamp": timestamp,
                "frame_id": "world",
                "id": "wdpr",
                "lifetime": {"sec": 0, "nsec": 0},
                "frame_locked": False,
                "metadata": [],
                "arrows": [],
                "cubes": [],
                "spheres": spheres,
                "cylinders": [],
                "lines": lines,
                "triangles": [],
                "texts": [],
                "models": [],
            }
        ],
    }


def _shares(tensions: np.ndarray) -> np.ndarray:
    """Each wire's colour: 0 (blue, slack) .. 1 (red, TENSION_FULL_SCALE_N and more), by the
    kernel the compiled 3D frames use (scene_kernels.tension_share)."""
    return tension_shares(np.ascontiguousarray(tensions, dtype=np.float64), TENSION_FULL_SCALE_N)


def scene_update(
    t_s: float, frame_points: np.ndarray, attachments: np.ndarray, tensions: np.ndarray
) -> dict:
    """One entity: a line per wire from its frame point to its platform point, coloured by its
    tension, and a sphere per frame point. (Numbers leave numpy as one list each.)"""
    share = _shares(tensions)
    return _scene(
        _time(t_s),
        frame_points.tolist(),
        attachments.tolist(),
        share.tolist(),
        (1.0 - share).tolist(),
    )


class SceneText:
    """The JSON text of :func:`scene_update` for fixed frame points, made from a template: the
    message with holes for the time, the platform points and the colours, which are filled with
    orjson's text of those numbers. The same bytes as ``orjson.dumps(scene_update(..))`` (tested)
    in a fifth of the time (4 against 23 us)."""

    def __init__(self, frame_points: np.ndarray, option: int = 0) -> None:
        self.n, self._option = len(frame_points), option
        holes = [[f"@{i}{k}" for k in "xyz"] for i in range(self.n)]
        text = orjson.dumps(
            _scene(
                {"sec": "@sec", "nsec": "@nsec"},
                frame_points.tolist(),
                holes,
                [f"@{i}r" for i in range(self.n)],
                [f"@{i}b" for i in range(self.n)],
            ),
            option=option,
        )
        text = text.replace(b"%", b"%%")
        order = ["@sec", "@nsec"] + [
            h for i in range(self.n) for h in (*holes[i], f"@{i}r", f"@{i}b")
        ]
        for hole in order:
            quoted = orjson.dumps(hole)
            assert text.count(quoted) == 1, hole
            text = text.replace(quoted, b"%s")
        self._template = text  # the holes in ``order``, which is how the numbers are laid out below
        _shares(np.zeros(self.n))  # loads its kernel now, not at the first frame

    def __call__(self, t_s: float, attachments: np.ndarray, tensions: np.ndarray) -> bytes:
        sec, nsec = divmod(int(round(t_s * 1e9)), 1_000_000_000)
        share = _shares(tensions)
        numbers = np.empty((self.n, 5))
        numbers[:, :3], numbers[:, 3], numbers[:, 4] = attachments, share, 1.0 - share
        texts = orjson.dumps(numbers.ravel(), option=self._option | orjson.OPT_SERIALIZE_NUMPY)[
            1:-1
        ].split(b",")
        return self._template % (str(sec).encode(), str(nsec).encode(), *texts)


def _protobuf_schema(message: Any) -> tuple[str, bytes]:
    from mcap_protobuf.schema import build_file_descriptor_set

    return message.DESCRIPTOR.full_name, build_file_descriptor_set(message).SerializeToString()


class ProtobufScene:
    """The end effector's FrameTransform and the wires' SceneUpdate as protobuf messages
    (foxglove-schemas-protobuf), with the content of :func:`frame_transform` and
    :func:`scene_update`. The messages are built once; each call sets what changes (the time,
    the pose, the platform points and the colours) and serializes them."""

    def __init__(self, frame_points: np.ndarray) -> None:
        from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
        from foxglove_schemas_protobuf.LinePrimitive_pb2 import LinePrimitive
        from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate

        self.frame_transform_schema = _protobuf_schema(FrameTransform)
        self.scene_update_schema = _protobuf_schema(SceneUpdate)
        self._transform = FrameTransform(parent_frame_id="world", child_frame_id="end_effector")
        self._update = SceneUpdate()
        entity = self._update.entities.add(frame_id="world", id="wdpr", frame_locked=False)
        entity.lifetime.SetInParent()
        self._entity = entity
        for b in np.asarray(frame_points, dtype=float).tolist():
            sphere = entity.spheres.add()
            sphere.pose.position.x, sphere.pose.position.y, sphere.pose.position.z = b
            sphere.pose.orientation.w = 1.0
            sphere.size.x = sphere.size.y = sphere.size.z = FRAME_POINT_SIZE_M
            c = _SPHERE_COLOUR
            sphere.color.r, sphere.color.g, sphere.color.b, sphere.color.a = (
                c["r"],
                c["g"],
                c["b"],
                c["a"],
            )
            line = entity.lines.add(
                type=LinePrimitive.LINE_STRIP, thickness=WIRE_THICKNESS_PX, scale_invariant=True
            )
            line.pose.orientation.w = 1.0
            start = line.points.add()
            start.x, start.y, start.z = b
            line.points.add()
            line.color.g, line.color.a = 0.2, 1.0
        self._scene_template()
        self._transform_template()

    def transform(self, t_s: float, pose: np.ndarray, R: np.ndarray) -> bytes:
        """The FrameTransform of ``pose`` with rotation matrix ``R``."""
        q = quaternion(R)
        values = np.array([*(float(v) for v in pose[:3]), q["x"], q["y"], q["z"], q["w"]])
        return self.transform_of(t_s, values)

    def transform_of(self, t_s: float, values: np.ndarray) -> bytes:
        """The FrameTransform of ``values`` (TRANSFORM_VALUES: translation x, y, z, rotation x,
        y, z, w; scene_kernels.frame_values makes them), from its template."""
        fill_doubles(self._transform_body, self._transform_holes, values)
        return self._stamp(t_s, self._transform_stamp_tag) + self._transform_body.tobytes()

    def transform_message(self, t_s: float, pose: np.ndarray, R: np.ndarray) -> Any:
        """The FrameTransform as a google.protobuf message, its fields set one by one."""
        m = self._transform
        m.timestamp.seconds, m.timestamp.nanos = divmod(int(round(t_s * 1e9)), 1_000_000_000)
        m.translation.x, m.translation.y, m.translation.z = (float(v) for v in pose[:3])
        q = quaternion(R)
        m.rotation.x, m.rotation.y, m.rotation.z, m.rotation.w = q["x"], q["y"], q["z"], q["w"]
        return m

    def scene(self, t_s: float, attachments: np.ndarray, tensions: np.ndarray) -> bytes:
        """The SceneUpdate: ``scene_message``'s bytes, from a template (see ``_scene_template``)."""
        values = np.empty((len(attachments), SCENE_VALUES))
        share = _shares(tensions)
        values[:, :3], values[:, 3], values[:, 4] = attachments, share, 1.0 - share
        return self.scene_of(t_s, values.reshape(-1))

    def scene_of(self, t_s: float, values: np.ndarray) -> bytes:
        """The SceneUpdate of ``values`` (wires x SCENE_VALUES, flat: each wire's end x, y, z,
        red, blue; scene_kernels.frame_values makes them), from its template."""
        fill_doubles(self._body, self._holes, values)
        entity = self._stamp(t_s, self._stamp_tag) + self._body.tobytes()
        return self._entities_tag + varint(len(entity)) + entity

    @staticmethod
    def _stamp(t_s: float, tag: bytes) -> bytes:
        """The timestamp field (``tag``) of time t_s: varints, made each time."""
        sec, nsec = divmod(int(round(t_s * 1e9)), 1_000_000_000)
        stamp = (field_tag(1, VARINT) + varint(sec) if sec else b"") + (
            field_tag(2, VARINT) + varint(nsec) if nsec else b""
        )
        return tag + varint(len(stamp)) + stamp

    def scene_message(self, t_s: float, attachments: np.ndarray, tensions: np.ndarray) -> Any:
        """The SceneUpdate as a google.protobuf message, its fields set one by one."""
        entity = self._entity
        entity.timestamp.seconds, entity.timestamp.nanos = divmod(
            int(round(t_s * 1e9)), 1_000_000_000
        )
        share = _shares(tensions).tolist()
        for line, a, s in zip(entity.lines, attachments.tolist(), share, strict=True):
            end = line.points[1]
            end.x, end.y, end.z = a
            line.color.r, line.color.b = s, 1.0 - s
        return self._update

    def _scene_template(self) -> None:
        """The entity without its timestamp, serialized once with a distinct placeholder in
        each double that changes (each line's end point and its red and blue), and where those
        placeholders' eight bytes are. A call writes the numbers' bytes there: every double of
        these messages is a fixed64 field, and one written as 0 is still read as 0 (proto3
        leaves zeros out, and takes them explicitly too). Only the timestamp, of varints, is
        made each time, and the two lengths before it. Faster than setting the 40
        fields of ``scene_message`` and serializing it (12 against 20 us)."""
        n = len(self._entity.lines)
        placeholders = np.array([1.0e300 + k * 1.0e285 for k in range(5 * n)]).reshape(n, 5)
        # the templates holes in the order of values: each line's end x, y, z, red, blue
        self.scene_message(0.0, placeholders[:, :3], np.zeros(n))
        for line, p in zip(self._entity.lines, placeholders, strict=True):
            line.color.r, line.color.b = p[3], p[4]
        self._entity.ClearField("timestamp")
        body = self._entity.SerializeToString()
        self._body = np.frombuffer(body, dtype=np.uint8).copy()
        self._holes = _holes(body, placeholders)
        fields = self._update.DESCRIPTOR.fields_by_name
        self._entities_tag = field_tag(fields["entities"].number, LENGTH_DELIMITED)
        stamp = self._entity.DESCRIPTOR.fields_by_name["timestamp"].number
        self._stamp_tag = field_tag(stamp, LENGTH_DELIMITED)

    def _transform_template(self) -> None:
        """The FrameTransform without its timestamp, with a placeholder in each of its seven
        doubles, as ``_scene_template`` does for the scene."""
        placeholders = np.array([1.0e300 + k * 1.0e285 for k in range(TRANSFORM_VALUES)])
        m = self._transform
        m.translation.x, m.translation.y, m.translation.z = placeholders[:3].tolist()
        m.rotation.x, m.rotation.y, m.rotation.z, m.rotation.w = placeholders[3:].tolist()
        m.ClearField("timestamp")
        body = m.SerializeToString()
        self._transform_body = np.frombuffer(body, dtype=np.uint8).copy()
        self._transform_holes = _holes(body, placeholders)
        # writes the placeholders where they are: loads the kernel now, not at the first frame
        fill_doubles(self._transform_body, self._transform_holes, placeholders)
        stamp = m.DESCRIPTOR.fields_by_name["timestamp"].number
        self._transform_stamp_tag = field_tag(stamp, LENGTH_DELIMITED)


def _holes(body: bytes, placeholders: np.ndarray) -> np.ndarray:
    """Where each placeholder's eight bytes begin in ``body`` (each must be there once), in the
    placeholders' order; the timestamp field, left out of ``body``, must come first (the lowest
    field number: serialized first), as the callers prepend it."""
    starts = []
    for value in placeholders.reshape(-1):
        raw = np.float64(value).tobytes()
        at = body.find(raw)
        if at < 0 or body.count(raw) != 1:
            raise AssertionError("a placeholder is not in the template once")
        starts.append(at)
    return np.array(starts, dtype=np.int64)
