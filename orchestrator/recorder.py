"""What is logged: signal groups of the components, and Foxglove 3D channels.

Topics and fields are documented in docs/log-format.md. A group's log time is the time its
values hold at: the reference and the controller's outputs at the start of a step (they are
samples taken there), the plant's outputs at its end.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wdpr.attitude import rotation_matrix
from wdpr.geometry import load_geometry
from wdpr.kinematics import wire_vectors

from .foxglove import FRAME_TRANSFORM_SCHEMA, SCENE_UPDATE_SCHEMA, frame_transform, scene_update
from .mcap_log import RunLogger, number_array_schema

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


class Recorder:
    def __init__(self, log: RunLogger, components: dict, step_s: float, log_every: int):
        self.log, self.step_s, self.log_every = log, step_s, log_every
        self._plans = []
        for g in GROUPS:
            comp = components.get(g.component)
            if comp is None:
                continue
            fields = {}
            for f in g.fields:
                idx, scalar = _indices(comp.outputs, f)
                if len(idx):
                    fields[f] = (idx, scalar)
            if fields:
                schema = number_array_schema(g.topic, {f: 0 if s else len(i) for f, (i, s) in fields.items()})
                channel = log.channel(g.topic, "wdpr" + g.topic.replace("/", "."), schema)
                self._plans.append((g, comp, fields, channel))
        self._plant = components.get("plant")
        self._fox_every = max(1, int(round(FOXGLOVE_PERIOD_S / step_s)))
        plant_geometry = getattr(self._plant, "geometry", None)  # the variant name a plant component reports
        self._geometry = load_geometry(plant_geometry) if plant_geometry else None
        if self._geometry is not None:
            self._pose_idx, _ = _indices(self._plant.outputs, "X")
            self._tension_idx, _ = _indices(self._plant.outputs, "T")
            self._tf = log.channel("/foxglove/end_effector", "foxglove.FrameTransform", FRAME_TRANSFORM_SCHEMA)
            self._scene = log.channel("/foxglove/wires", "foxglove.SceneUpdate", SCENE_UPDATE_SCHEMA)
            # load the compiled kernels now, not inside the first step
            wire_vectors(self._geometry.frame_points_m, self._geometry.platform_points_m, np.zeros(6))
            rotation_matrix(0.0, 0.0, 0.0)

    def record(self, k: int, t: float, initial: bool = False) -> None:
        """After step k (which began at t); ``initial`` logs the plant's state at t before any step."""
        if not initial and k % self.log_every:
            return
        for g, comp, fields, channel in self._plans:
            if initial and not g.at_end:
                continue
            stamp = t if initial else (t + self.step_s if g.at_end else t)
            msg = {"t": stamp}
            for f, (idx, scalar) in fields.items():
                msg[f] = float(comp.out_values[idx[0]]) if scalar else comp.out_values[idx]
            self.log.write(channel, stamp, msg)
        if self._geometry is not None and (initial or k % self._fox_every == 0):
            stamp = t if initial else t + self.step_s
            pose = self._plant.out_values[self._pose_idx]
            if np.all(np.isfinite(pose)):
                self.log.write(self._tf, stamp, frame_transform(stamp, pose, rotation_matrix(*pose[3:])))
                r, _, _ = wire_vectors(self._geometry.frame_points_m, self._geometry.platform_points_m, pose)
                self.log.write(self._scene, stamp, scene_update(stamp, self._geometry.frame_points_m, pose[:3] + r,
                                                                self._plant.out_values[self._tension_idx]))

