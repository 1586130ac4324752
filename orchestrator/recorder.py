"""What is logged: signal groups of the components, and Foxglove 3D channels.

Topics and fields are documented in docs/log-format.md. A group's log time is the time its
values hold at: the reference and the controller's outputs at the start of a step (they are
samples taken there), the plant's outputs at its end.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
import orjson

from wdpr.attitude import rotation_matrix
from wdpr.geometry import load_geometry
from wdpr.kinematics import wire_vectors

from .foxglove import FRAME_TRANSFORM_SCHEMA, SCENE_UPDATE_SCHEMA, frame_transform, scene_update
from .mcap_log import OPTIONS, RunLogger, encoded, number_array_schema

FOXGLOVE_PERIOD_S = 0.02  # 50 Hz is plenty for a 3D view


@dataclass(frozen=True)
class Group:
    topic: str
    component: str
    fields: tuple[str, ...]
    at_end: bool  # values hold at the end of the step (plant) or at its start (samples)


GROUPS = (
    Group("/reference", "trajectory", ("Xd", "dXd", "ddXd"), False),
    Group("/disturbance", "disturbance", ("w",), False),
    Group("/controller/output", "controller", ("tau", "T_cmd", "e", "tension_margin_N", "saturated", "tensions_feasible"), False),
    Group("/controller/rbf", "controller", ("z_hat", "weight_norm"), False),
    Group("/plant/state", "plant", ("X", "dX"), True),
    Group("/plant/tensions", "plant", ("T", "n_slack"), True),
    Group("/plant/motors", "plant", ("theta", "dtheta", "L"), True),
)


def _indices(outputs: list[str], field: str) -> tuple[np.ndarray, bool]:
    if field in outputs:
        return np.array([outputs.index(field)]), True
    idx = [i for i, n in enumerate(outputs) if n.startswith(field + "[")]
    return np.array(idx), False


def _numbers(values: np.ndarray) -> list[bytes]:
    """orjson's text of each number of a 1-D array (NaN and infinities as null)."""
    return orjson.dumps(np.ascontiguousarray(values), option=OPTIONS)[1:-1].split(b",")


def _rows(values: np.ndarray) -> list[bytes]:
    """orjson's text of each row of a 2-D array, without its brackets: "a,b,c"."""
    return orjson.dumps(np.ascontiguousarray(values), option=OPTIONS)[2:-2].split(b"],[")


class Recorder:
    """Writes blocks of the master's rows ([k, t, initial] + every component's outputs, each
    component's from its ``column``) as the messages of docs/log-format.md.

    A block's messages are made a group at a time: orjson writes each field's column of the
    block as one array, which is cut into the rows' texts and put into the group's message
    template. The text is what ``orjson.dumps({"t": t, field: values, ..})`` writes for each
    message on its own (tested), in 60 % of the time. Messages go to the log in the order
    of the rows, a row's groups in the order of GROUPS, then the row's Foxglove messages.
    """

    def __init__(self, log: RunLogger, components: dict, step_s: float, log_every: int):
        self.log, self.step_s, self.log_every = log, step_s, log_every
        self._plans = []  # (group, channel, message template, [(columns in a row, scalar)])
        for g in GROUPS:
            comp = components.get(g.component)
            if comp is None:
                continue
            fields = {}
            for f in g.fields:
                idx, scalar = _indices(comp.outputs, f)
                if len(idx):
                    fields[f] = (comp.column + idx, scalar)
            if fields:
                schema = number_array_schema(g.topic, {f: 0 if s else len(i) for f, (i, s) in fields.items()})
                channel = log.channel(g.topic, "wdpr" + g.topic.replace("/", "."), schema)
                template = b'{"t":%s' + b"".join(b"," + orjson.dumps(f).replace(b"%", b"%%") + (b":%s" if s else b":[%s]")
                                                 for f, (_, s) in fields.items()) + b"}"
                self._plans.append((g, channel, template, list(fields.values())))
        self._plant = components.get("plant")
        self._fox_every = max(1, int(round(FOXGLOVE_PERIOD_S / step_s)))
        plant_geometry = getattr(self._plant, "geometry", None)  # the variant name a plant component reports
        self._geometry = load_geometry(plant_geometry) if plant_geometry else None
        if self._geometry is not None:
            self._pose_cols = self._plant.column + _indices(self._plant.outputs, "X")[0]
            self._tension_cols = self._plant.column + _indices(self._plant.outputs, "T")[0]
            self._tf = log.channel("/foxglove/end_effector", "foxglove.FrameTransform", FRAME_TRANSFORM_SCHEMA)
            self._scene = log.channel("/foxglove/wires", "foxglove.SceneUpdate", SCENE_UPDATE_SCHEMA)
            # load the compiled kernels now, not inside the first step
            wire_vectors(self._geometry.frame_points_m, self._geometry.platform_points_m, np.zeros(6))
            rotation_matrix(0.0, 0.0, 0.0)

    def record_block(self, block: np.ndarray) -> None:
        """Rows [k, t, initial, outputs..]: row k after step k (which began at t), or, ``initial``
        (k = 0), the plant's state at t before any step (only the groups that hold at a step's end)."""
        k, t, initial = block[:, 0].astype(np.int64), block[:, 1], block[:, 2] != 0
        logged = initial | (k % self.log_every == 0)
        rows = np.flatnonzero(logged)
        if len(rows) == 0:
            return
        block, k, t, initial = block[rows], k[rows], t[rows], initial[rows]
        end = np.where(initial, t, t + self.step_s)  # the stamp of the values that hold at a step's end
        stamps = {False: (_numbers(t), np.rint(t * 1e9).astype(np.int64).tolist()),
                  True: (_numbers(end), np.rint(end * 1e9).astype(np.int64).tolist())}
        streams = []  # per group: its (channel, time in ns, text) of each row; text None: not logged
        for g, channel, template, fields in self._plans:
            texts, times = stamps[g.at_end]
            parts = [texts] + [_numbers(block[:, cols[0]]) if scalar else _rows(block[:, cols]) for cols, scalar in fields]
            texts = list(map(template.__mod__, zip(*parts)))
            if not g.at_end and initial.any():
                texts = [None if first else text for text, first in zip(texts, initial)]
            streams.append(zip(itertools.repeat(channel), times, texts))
        messages = list(itertools.chain.from_iterable(zip(*streams)))  # row by row, a row's groups in order
        if self._geometry is not None:
            per_row = len(streams)
            for i in reversed(np.flatnonzero(initial | (k % self._fox_every == 0)).tolist()):
                messages[(i + 1) * per_row:(i + 1) * per_row] = self._foxglove(float(end[i]), block[i])
        if initial.any():
            messages = [m for m in messages if m[2] is not None]
        self.log.write_many(messages)

    def _foxglove(self, stamp: float, row: np.ndarray) -> list[tuple[int, int, bytes]]:
        pose = row[self._pose_cols]
        if not np.all(np.isfinite(pose)):
            return []
        r, _, _ = wire_vectors(self._geometry.frame_points_m, self._geometry.platform_points_m, pose)
        return [encoded(self._tf, stamp, frame_transform(stamp, pose, rotation_matrix(*pose[3:]))),
                encoded(self._scene, stamp, scene_update(stamp, self._geometry.frame_points_m, pose[:3] + r,
                                                         row[self._tension_cols]))]
