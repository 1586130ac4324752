"""Foxglove's well-known message shapes (JSON encoding), so a run can be watched in its 3D panel:
``foxglove.FrameTransform`` for the end effector and ``foxglove.SceneUpdate`` for the wires
(coloured by tension: blue slack -> red at TENSION_FULL_SCALE_N) and the frame points."""

from __future__ import annotations

import json

import numpy as np

TENSION_FULL_SCALE_N = 100.0
WIRE_THICKNESS_PX = 3.0
FRAME_POINT_SIZE_M = 0.02


def _time(t_s: float) -> dict:
    ns = int(round(t_s * 1e9))
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def _vec3(name: str) -> dict:
    return {"type": "object", "title": name, "properties": {k: {"type": "number"} for k in "xyz"}}


_TIME = {"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}}
FRAME_TRANSFORM_SCHEMA = json.dumps({
    "title": "foxglove.FrameTransform", "type": "object",
    "properties": {"timestamp": _TIME, "parent_frame_id": {"type": "string"}, "child_frame_id": {"type": "string"},
                   "translation": _vec3("foxglove.Vector3"),
                   "rotation": {"type": "object", "properties": {k: {"type": "number"} for k in "xyzw"}}},
}).encode()
SCENE_UPDATE_SCHEMA = json.dumps({
    "title": "foxglove.SceneUpdate", "type": "object",
    "properties": {"deletions": {"type": "array"}, "entities": {"type": "array", "items": {"type": "object"}}},
}).encode()


def quaternion(R: np.ndarray) -> dict:
    """Unit quaternion {x, y, z, w} of a rotation matrix (Shepperd's method)."""
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr > 0:
        s = 2.0 * np.sqrt(tr + 1.0)
        w, x, y, z = 0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        w, x, y, z = (R[2, 1] - R[1, 2]) / s, 0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s
    elif R[1, 1] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        w, x, y, z = (R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s
    else:
        s = 2.0 * np.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        w, x, y, z = (R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s
    return {"x": float(x), "y": float(y), "z": float(z), "w": float(w)}


def frame_transform(t_s: float, pose: np.ndarray, R: np.ndarray) -> dict:
    return {"timestamp": _time(t_s), "parent_frame_id": "world", "child_frame_id": "end_effector",
            "translation": {"x": float(pose[0]), "y": float(pose[1]), "z": float(pose[2])}, "rotation": quaternion(R)}


_ORIGIN_POSE = {"position": {"x": 0.0, "y": 0.0, "z": 0.0}, "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}}
_SPHERE_SIZE = {"x": FRAME_POINT_SIZE_M, "y": FRAME_POINT_SIZE_M, "z": FRAME_POINT_SIZE_M}
_SPHERE_COLOUR = {"r": 0.8, "g": 0.8, "b": 0.8, "a": 1.0}


def _xyz(v: list[float]) -> dict:
    return {"x": v[0], "y": v[1], "z": v[2]}


def scene_update(t_s: float, frame_points: np.ndarray, attachments: np.ndarray, tensions: np.ndarray) -> dict:
    """One entity: a line per wire from its frame point to its platform point, coloured by its
    tension, and a sphere per frame point. (Numbers leave numpy as one list each: building the
    message costs 14 us, not 50.)"""
    frame = frame_points.tolist()
    share = np.clip(np.asarray(tensions) / TENSION_FULL_SCALE_N, 0.0, 1.0).tolist()
    lines = [{"type": 0, "pose": _ORIGIN_POSE, "thickness": WIRE_THICKNESS_PX, "scale_invariant": True,
              "points": [_xyz(b), _xyz(a)], "color": {"r": f, "g": 0.2, "b": 1.0 - f, "a": 1.0}, "colors": [], "indices": []}
             for b, a, f in zip(frame, attachments.tolist(), share)]
    spheres = [{"pose": {"position": _xyz(b), "orientation": _ORIGIN_POSE["orientation"]}, "size": _SPHERE_SIZE,
                "color": _SPHERE_COLOUR} for b in frame]
    return {"deletions": [], "entities": [{"timestamp": _time(t_s), "frame_id": "world", "id": "wdpr", "lifetime": {"sec": 0, "nsec": 0},
                                          "frame_locked": False, "metadata": [], "arrows": [], "cubes": [],
                                          "spheres": spheres, "cylinders": [], "lines": lines, "triangles": [],
                                          "texts": [], "models": []}]}
