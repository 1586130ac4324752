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

from orchestrator.log.channels import (
    TRANSFORM_TOPIC,
    WIRES_TOPIC,
    ChannelSchema,
    Scene3D,
    group_channel,
)
from orchestrator.log.mcap_writer import DEFAULT_ENCODING
from orchestrator.log.recorder import GROUPS, _geometry_or_none, _indices
from wdpr.errors import WdprError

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

        def channel(topic: str, schema: ChannelSchema) -> foxglove.Channel:
            return foxglove.Channel(
                topic,
                schema=foxglove.Schema(
                    name=schema.name, encoding=schema.encoding, data=schema.data
                ),
                message_encoding=schema.message_encoding,
                context=self._context,
            )

        # (channel, its encoding, at_end, component's out_values, [(field, indices, scalar)])
        self._groups = []
        for g in GROUPS:
            comp = components.get(g.component)
            if comp is None:
                continue
            fields = [(f, *_indices(comp.outputs, f)) for f in g.fields]
            fields = [(f, idx, scalar) for f, idx, scalar in fields if len(idx)]
            if fields:
                sizes = {f: 0 if scalar else len(idx) for f, idx, scalar in fields}
                group = group_channel(g.topic, sizes, encoding)
                self._groups.append(
                    (channel(g.topic, group.schema), group, g.at_end, comp.out_values, fields)
                )
        plant = components.get("plant")
        geo = _geometry_or_none(plant.geometry if plant is not None else None)
        self._scene = None
        if geo is not None and plant is not None:
            # its kernels loaded now, not in the first publication (0.5 s of a fresh process)
            scene = Scene3D(geo, encoding)
            self._scene = (
                scene,
                plant.out_values,
                _indices(plant.outputs, "X")[0],
                _indices(plant.outputs, "T")[0],
                channel(TRANSFORM_TOPIC, scene.transform_schema),
                channel(WIRES_TOPIC, scene.wires_schema),
            )
        self.published = 0  # steps published

    def publish(self, t: float, initial: bool = False) -> None:
        """The messages of the step that began at t (the state at t before any step: ``initial``)."""
        end = t if initial else t + self.step_s
        for channel, group, at_end, values, fields in self._groups:
            if initial and not at_end:
                continue
            stamp = end if at_end else t
            message = {
                name: values[idx[0]] if scalar else values[idx] for name, idx, scalar in fields
            }
            channel.log(group.encode(stamp, message), log_time=int(round(stamp * 1e9)))
        if self._scene is not None:
            scene, values, pose_idx, tension_idx, transform, wires = self._scene
            pair = scene.messages(end, values[pose_idx], values[tension_idx])
            if pair is not None:
                stamp_ns = int(round(end * 1e9))
                transform.log(pair[0], log_time=stamp_ns)
                wires.log(pair[1], log_time=stamp_ns)
        self.published += 1

    def close(self) -> None:
        self.server.stop()
