"""The live view: a Foxglove WebSocket server (`foxglove-sdk`) that serves a run while it goes.

The same topics, schemas and message bytes as the run's log (orchestrator.log.recorder, the
protobuf or JSON of docs/log-format.md): every signal group of the components, and the 3D
scene (the end effector's FrameTransform and the wires as a SceneUpdate) when the plant has a
geometry. What a viewer can
draw, not every step: the messages of one step are published at most every ``period_s`` of wall
time (50 Hz by default), each at its simulation time, so that the Foxglove app shows the robot
moving in real time and plots the signals as they come, whatever the run's real-time factor. A
message is byte for byte the log's message of the same topic and time (tested).

It runs in a process of its own (orchestrator.log.live_process): the master looks at the clock in
the callback it already makes every few steps (every 16 steps at most with the live view on)
and, when a publication is due, hands the process one row of the components' outputs
(``benchmarks/bench_live.py`` measures the cost). The server listens on 127.0.0.1 unless told
otherwise; port 0 takes any free port (``url`` says which).
"""

from __future__ import annotations

import numpy as np
import orjson

from orchestrator.log.foxglove import (
    FRAME_TRANSFORM_SCHEMA,
    SCENE_UPDATE_SCHEMA,
    ProtobufScene,
    SceneText,
    frame_transform,
)
from orchestrator.log.mcap_writer import DEFAULT_ENCODING, OPTIONS, number_array_schema
from orchestrator.log.protobuf_schemas import signal_schema
from orchestrator.log.recorder import GROUPS, _indices
from wdpr.attitude import rotation_matrix
from wdpr.errors import WdprError
from wdpr.kinematics import wire_vectors

PERIOD_S = 0.02


class LiveView:
    def __init__(
        self,
        components: dict,
        step_s: float,
        host: str = "127.0.0.1",
        port: int = 8765,
        period_s: float = PERIOD_S,
        encoding: str = DEFAULT_ENCODING,
    ) -> None:
        import foxglove

        self.step_s, self.period_s = step_s, period_s
        self._protobuf = encoding == "protobuf"
        self._context = foxglove.Context()
        try:
            self.server = foxglove.start_server(
                context=self._context, host=host, port=port, name="wdpr-cosim"
            )
        except Exception as exc:  # the SDK's own error type: a port in use, an address not ours
            raise WdprError(
                f"live view: cannot listen on {host}:{port} "
                f"({str(exc).splitlines()[0] if str(exc) else type(exc).__name__})"
            ) from exc
        self.url = f"ws://{host}:{self.server.port}"

        def channel(topic: str, schema_name: str, schema: bytes) -> foxglove.Channel:
            return foxglove.Channel(
                topic,
                schema=foxglove.Schema(
                    name=schema_name,
                    encoding="protobuf" if self._protobuf else "jsonschema",
                    data=schema,
                ),
                message_encoding="protobuf" if self._protobuf else "json",
                context=self._context,
            )

        # (channel, at_end, component's out_values, [(field, indices, scalar)], protobuf schema)
        self._groups = []
        for g in GROUPS:
            comp = components.get(g.component)
            if comp is None:
                continue
            fields = [(f, *_indices(comp.outputs, f)) for f in g.fields]
            fields = [(f, idx, scalar) for f, idx, scalar in fields if len(idx)]
            if fields:
                sizes = {f: 0 if scalar else len(idx) for f, idx, scalar in fields}
                proto = signal_schema(g.topic, sizes) if self._protobuf else None
                self._groups.append(
                    (
                        channel(g.topic, proto.name, proto.data)
                        if proto is not None
                        else channel(
                            g.topic,
                            "wdpr" + g.topic.replace("/", "."),
                            number_array_schema(g.topic, sizes),
                        ),
                        g.at_end,
                        comp.out_values,
                        fields,
                        proto,
                    )
                )
        plant = components.get("plant")
        from orchestrator.log.recorder import _geometry_or_none

        geo = _geometry_or_none(plant.geometry if plant is not None else None)
        self._scene = None
        if geo is not None and plant is not None:
            pose_idx, tension_idx = _indices(plant.outputs, "X")[0], _indices(plant.outputs, "T")[0]
            # load the compiled kernels now,
            # not in the first publication (0.5 s of a fresh process's time)
            wire_vectors(geo.frame_points_m, geo.platform_points_m, np.zeros(6))
            rotation_matrix(0.0, 0.0, 0.0)
            proto_scene = ProtobufScene(geo.frame_points_m) if self._protobuf else None
            transform_schema, wires_schema = (
                (proto_scene.frame_transform_schema, proto_scene.scene_update_schema)
                if proto_scene is not None
                else (
                    ("foxglove.FrameTransform", FRAME_TRANSFORM_SCHEMA),
                    ("foxglove.SceneUpdate", SCENE_UPDATE_SCHEMA),
                )
            )
            self._scene = (
                geo,
                plant.out_values,
                pose_idx,
                tension_idx,
                proto_scene or SceneText(geo.frame_points_m, OPTIONS),
                channel("/foxglove/end_effector", *transform_schema),
                channel("/foxglove/wires", *wires_schema),
            )
        self.published = 0  # steps published

    def publish(self, t: float, initial: bool = False) -> None:
        """The messages of the step that began at t (the state at t before any step: ``initial``)."""
        end = t if initial else t + self.step_s
        for channel, at_end, values, fields, proto in self._groups:
            if initial and not at_end:
                continue
            stamp = end if at_end else t
            message = {"t": stamp}
            for name, idx, scalar in fields:
                message[name] = values[idx[0]] if scalar else values[idx]
            data = (
                proto.encode(stamp, message)
                if proto is not None
                else orjson.dumps(message, option=OPTIONS)
            )
            channel.log(data, log_time=int(round(stamp * 1e9)))
        if self._scene is not None:
            geo, values, pose_idx, tension_idx, scene, transform, wires = self._scene
            pose = values[pose_idx]
            if np.all(np.isfinite(pose)):
                r, _, _ = wire_vectors(geo.frame_points_m, geo.platform_points_m, pose)
                stamp_ns = int(round(end * 1e9))
                R = rotation_matrix(*pose[3:])
                if isinstance(scene, ProtobufScene):
                    transform.log(scene.transform(end, pose, R), log_time=stamp_ns)
                    wires.log(
                        scene.scene(end, pose[:3] + r, values[tension_idx]), log_time=stamp_ns
                    )
                else:
                    transform.log(
                        orjson.dumps(frame_transform(end, pose, R), option=OPTIONS),
                        log_time=stamp_ns,
                    )
                    wires.log(scene(end, pose[:3] + r, values[tension_idx]), log_time=stamp_ns)
        self.published += 1

    def close(self) -> None:
        self.server.stop()
