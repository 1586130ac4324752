"""The 3D view's numbers of a pose in one compiled call: the end effector's translation and
quaternion, and each wire's end point and colour (orchestrator/log/foxglove.py lays them out as
messages). The log writer makes a 3D frame every 20 ms of a run; in Python (numpy's small-array
calls, the quaternion in floats) a frame cost 136 us against the 30 us a row of everything else
on 2026-12-21, a third of the writer's main thread. Kernels here, not in wdpr/: they are the log's
layout of the physics' numbers (wdpr's kinematics and attitude do the physics).
"""

from __future__ import annotations

import math

import numpy as np

from wdpr.attitude import rotation_matrix
from wdpr.jit import kernel
from wdpr.kinematics import wire_vectors

TRANSFORM_VALUES = 7  # translation x, y, z, then rotation x, y, z, w
SCENE_VALUES = 5  # per wire: its end's x, y, z, then red and blue


@kernel
def quaternion_xyzw(R: np.ndarray) -> tuple[float, float, float, float]:
    """(x, y, z, w) of the unit quaternion of a rotation matrix (Shepperd's method)."""
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr > 0:
        s = 2.0 * math.sqrt(tr + 1.0)
        w, x, y, z = (
            0.25 * s,
            (R[2, 1] - R[1, 2]) / s,
            (R[0, 2] - R[2, 0]) / s,
            (R[1, 0] - R[0, 1]) / s,
        )
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        w, x, y, z = (
            (R[2, 1] - R[1, 2]) / s,
            0.25 * s,
            (R[0, 1] + R[1, 0]) / s,
            (R[0, 2] + R[2, 0]) / s,
        )
    elif R[1, 1] > R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        w, x, y, z = (
            (R[0, 2] - R[2, 0]) / s,
            (R[0, 1] + R[1, 0]) / s,
            0.25 * s,
            (R[1, 2] + R[2, 1]) / s,
        )
    else:
        s = 2.0 * math.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        w, x, y, z = (
            (R[1, 0] - R[0, 1]) / s,
            (R[0, 2] + R[2, 0]) / s,
            (R[1, 2] + R[2, 1]) / s,
            0.25 * s,
        )
    return x, y, z, w


@kernel
def tension_share(tension_N: float, full_scale_N: float) -> float:
    """A wire's colour: 0 (blue, slack) .. 1 (red, full_scale_N and more); NaN stays NaN."""
    share = tension_N / full_scale_N
    if share < 0.0:
        return 0.0
    if share > 1.0:
        return 1.0
    return share


@kernel
def tension_shares(tensions: np.ndarray, full_scale_N: float) -> np.ndarray:
    """:func:`tension_share` of each wire."""
    out = np.empty(tensions.shape[0])
    for i in range(tensions.shape[0]):
        out[i] = tension_share(tensions[i], full_scale_N)
    return out


@kernel
def frame_values(
    B: np.ndarray,
    P: np.ndarray,
    pose: np.ndarray,
    tensions: np.ndarray,
    full_scale_N: float,
    transform: np.ndarray,
    scene: np.ndarray,
) -> bool:
    """Fill ``transform`` (TRANSFORM_VALUES,) and ``scene`` (wires, SCENE_VALUES) for ``pose``
    (6,) with the wires' ``tensions``; False (nothing written) for a pose that is not finite."""
    for v in pose:
        if not math.isfinite(v):
            return False
    r, _, _ = wire_vectors(B, P, pose)
    x, y, z, w = quaternion_xyzw(rotation_matrix(pose[3], pose[4], pose[5]))
    transform[0], transform[1], transform[2] = pose[0], pose[1], pose[2]
    transform[3], transform[4], transform[5], transform[6] = x, y, z, w
    for i in range(r.shape[0]):
        for k in range(3):
            scene[i, k] = pose[k] + r[i, k]
        share = tension_share(tensions[i], full_scale_N)
        scene[i, 3], scene[i, 4] = share, 1.0 - share
    return True


@kernel
def fill_doubles(body: np.ndarray, starts: np.ndarray, values: np.ndarray) -> None:
    """Write values[j] (little-endian, as protobuf's fixed64) at body[starts[j]:starts[j] + 8]."""
    raw = values.view(np.uint8)
    for j in range(starts.shape[0]):
        for b in range(8):
            body[starts[j] + b] = raw[8 * j + b]
