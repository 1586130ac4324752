"""What is logged: signal groups of the components, and Foxglove 3D channels.

Topics and fields are documented in docs/log-format.md. A group's log time is the time its
values hold at: the reference and the controller's outputs at the start of a step (they are
samples taken there), the plant's outputs at its end.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, cast

import numpy as np
import orjson

from orchestrator.log.channels import (
    TRANSFORM_TOPIC,
    WIRES_TOPIC,
    Scene3D,
    check_encoding,
    group_channel,
)
from orchestrator.log.mcap_writer import DEFAULT_ENCODING, LOG_ENCODINGS, OPTIONS, RunLogger
from orchestrator.log.message_records import (
    MESSAGE_HEAD_BYTES,
    TEXT_MAX_BYTES,
    ExtraMessages,
    Records,
    Templates,
    assemble_records,
    number_spans,
)
from wdpr.errors import WdprError
from wdpr.geometry import load_geometry

if TYPE_CHECKING:
    from wdpr.geometry import Geometry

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
    Group(
        "/controller/output",
        "controller",
        ("tau", "T_cmd", "e", "tension_margin_N", "saturated", "tensions_feasible"),
        False,
    ),
    Group("/controller/rbf", "controller", ("z_hat", "zeta", "weight_norm"), False),
    Group("/plant/state", "plant", ("X", "dX"), True),
    Group("/plant/tensions", "plant", ("T", "n_slack"), True),
    Group("/plant/motors", "plant", ("theta", "dtheta", "L"), True),
)


def _indices(outputs: list[str], field: str) -> tuple[np.ndarray, bool]:
    if field in outputs:
        return np.array([outputs.index(field)]), True
    idx = [i for i, n in enumerate(outputs) if n.startswith(field + "[")]
    return np.array(idx), False


def _geometry_or_none(name: str | None) -> Geometry | None:
    """The plant's geometry for the 3D scene, or None: without a geometry, or with one that does
    not exist (the plant refuses it at initialisation and the run stops with that message; the
    log must still get the run's outcome, not end with a writer that failed here)."""
    if not name:
        return None
    try:
        return load_geometry(name)
    except WdprError:
        return None


# the columns of a block's numbers that hold a message's "t" (see record_block)
END_STAMP, START_STAMP = (0, 1)


def _json_template(stamp: int, fields: dict[str, tuple[np.ndarray, bool]]) -> list[bytes | int]:
    """A group's JSON message as literal bytes and row columns: ``{"t":<stamp>,"X":[..],..}``."""
    parts: list[bytes | int] = [b'{"t":', stamp]
    for f, (cols, scalar) in fields.items():
        name = b"," + orjson.dumps(f) + b":"
        if scalar:
            parts += [name, int(cols[0])]
        else:
            parts += [name + b"[", int(cols[0])]
            parts += [p for c in cols[1:] for p in (b",", int(c))]
            parts.append(b"]")
    return [*parts, b"}"]


class Recorder:
    """Writes blocks of the master's rows ([k, t, initial] + every component's outputs, each
    component's from its ``column``) as the messages of docs/log-format.md.

    Each group's message is a template (``orchestrator.log.message_records``) over the row's
    numbers, which compiled code fills into the Message records of a block. Protobuf (the
    default): the template is the message's tags and lengths around the raw doubles of the
    row's columns (``orchestrator.log.protobuf_schemas``). JSON: orjson writes a block's numbers
    in one call, and the template is the keys and brackets around their texts; the text is what
    ``orjson.dumps({"t": t, field: values, ..})`` writes for each message on its own (tested).
    Messages go to the log in the order of the rows, a row's groups in the order of GROUPS,
    then the row's Foxglove messages.
    """

    def __init__(
        self,
        log: RunLogger,
        components: dict,
        step_s: float,
        log_every: int,
        encoding: str = DEFAULT_ENCODING,
    ) -> None:
        check_encoding(encoding)
        self.log, self.step_s, self.log_every = log, step_s, log_every
        self.protobuf = encoding == "protobuf"
        self._byte_starts = self._byte_ends = np.zeros(0, dtype=np.int64)  # see _number_bytes
        templates = Templates(b"", 8) if self.protobuf else Templates()
        channels, at_end = [], []
        for g in GROUPS:
            comp = components.get(g.component)
            if comp is None:
                continue
            fields = {}
            for f in g.fields:
                idx, scalar = _indices(comp.outputs, f)
                if len(idx):
                    fields[f] = (comp.column + idx, scalar)
            if not fields:
                continue
            sizes = {f: 0 if s else len(i) for f, (i, s) in fields.items()}
            stamp = END_STAMP if g.at_end else START_STAMP
            channel = group_channel(g.topic, sizes, encoding)
            channels.append(log.channel(g.topic, *channel.schema.fields()))
            templates.add(
                channel.protobuf.template(stamp, {f: i for f, (i, _) in fields.items()})
                if channel.protobuf is not None
                else _json_template(stamp, fields)
            )
            at_end.append(g.at_end)
        self._channels = np.array(channels, dtype=np.int64)
        self._at_end = np.array(at_end, dtype=bool)
        self._templates, self._most_bytes = templates.arrays()
        self._out = np.zeros(0, dtype=np.uint8)
        self._plant = components.get("plant")
        self._fox_every = max(1, int(round(FOXGLOVE_PERIOD_S / step_s)))
        # the variant name a plant component reports
        plant_geometry = self._plant.geometry if self._plant is not None else None
        self._geometry = _geometry_or_none(plant_geometry)
        if self._geometry is not None and self._plant is not None:
            self._pose_cols = self._plant.column + _indices(self._plant.outputs, "X")[0]
            self._tension_cols = self._plant.column + _indices(self._plant.outputs, "T")[0]
            self._scene3d = Scene3D(self._geometry, encoding)
            self._tf = log.channel(TRANSFORM_TOPIC, *self._scene3d.transform_schema.fields())
            self._scene = log.channel(WIRES_TOPIC, *self._scene3d.wires_schema.fields())
        # compiles (or loads) the record kernels before the first block
        self.record_block(np.zeros((0, 3)))

    def record_block(self, block: np.ndarray) -> None:
        """Rows [k, t, initial, outputs..]: row k after step k (which began at t), or, ``initial``
        (k = 0), the plant's state at t before any step (only the groups that hold at a step's end)."""
        k, initial = block[:, 0].astype(np.int64), block[:, 2] != 0
        # the logged rows (a copy; a plain one when every row is: half a masked one's time)
        numbers = (
            block.copy() if self.log_every == 1 else block[initial | (k % self.log_every == 0)]
        )
        k, t, initial = numbers[:, 0].astype(np.int64), numbers[:, 1].copy(), numbers[:, 2] != 0
        # the stamp of the values that hold at a step's end
        end = np.where(initial, t, t + self.step_s)
        numbers[:, END_STAMP], numbers[:, START_STAMP] = end, t
        present = np.ones((len(numbers), len(self._channels)), dtype=bool)
        # the state before any step: only the values that hold at a step's end
        present[initial] = self._at_end
        times_ns = np.where(
            self._at_end,
            np.rint(end * 1e9).astype(np.int64)[:, None],
            np.rint(t * 1e9).astype(np.int64)[:, None],
        )
        extra = ExtraMessages.pack(
            []
            if self._geometry is None
            else [
                (i, *message)
                for i in np.flatnonzero(initial | (k % self._fox_every == 0)).tolist()
                for message in self._foxglove(float(end[i]), numbers[i])
            ]
        )
        text, starts, ends = (
            self._number_bytes(numbers) if self.protobuf else self._number_texts(numbers)
        )
        out = self._records(
            len(numbers) * int(self._most_bytes.sum())
            + len(extra.data)
            + MESSAGE_HEAD_BYTES * len(extra.rows),
            present.size + len(extra.rows),
        )
        m = assemble_records(
            text,
            starts,
            ends,
            numbers.shape[1],
            present,
            times_ns,
            self._channels,
            self._templates,
            extra,
            out,
        )
        if m:
            self.log.write_records(
                out.records[: out.ends[m - 1]], out.channels[:m], out.times_ns[:m], out.ends[:m]
            )

    def _number_bytes(self, numbers: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The rows' doubles as bytes (little-endian, as protobuf writes them), and where each
        number's eight begin and end (views of spans made once, for the largest block yet)."""
        raw = np.ascontiguousarray(numbers, dtype="<f8").view(np.uint8).reshape(-1)
        n = numbers.size + 1
        if len(self._byte_starts) < n:
            self._byte_starts = np.arange(0, 8 * n, 8, dtype=np.int64)
            self._byte_ends = self._byte_starts + 8
        return raw, self._byte_starts[:n], self._byte_ends[:n]

    @staticmethod
    def _number_texts(numbers: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """orjson's text of a 2-D array of numbers, and where each number's text begins and ends."""
        text = np.frombuffer(orjson.dumps(numbers, option=OPTIONS), dtype=np.uint8)
        if len(text) > TEXT_MAX_BYTES:
            raise ValueError(
                f"a block of {len(numbers)} logged rows makes {len(text)} bytes of numbers; at most "
                f"{TEXT_MAX_BYTES} fit in one record_block call: give fewer rows at a time"
            )
        starts, ends = (
            np.empty(numbers.size + 1, dtype=np.int64),
            np.empty(numbers.size + 1, dtype=np.int64),
        )
        if number_spans(text, starts, ends) != numbers.size:
            raise ValueError(
                f"orjson's text of a {numbers.shape} block does not hold {numbers.size} numbers"
            )
        return text, starts, ends

    def _records(self, n_bytes: int, n_messages: int) -> Records:
        """Room for this many bytes of records and messages (the byte buffer is kept between blocks)."""
        if len(self._out) < n_bytes:
            self._out = np.zeros(2 * n_bytes, dtype=np.uint8)
        return Records(self._out, *(np.empty(n_messages, dtype=np.int64) for _ in range(3)))

    def _foxglove(self, stamp: float, row: np.ndarray) -> list[tuple[int, int, bytes]]:
        pair = self._scene3d.messages(stamp, row[self._pose_cols], row[self._tension_cols])
        if pair is None:
            return []
        stamp_ns = int(round(stamp * 1e9))
        return [(self._tf, stamp_ns, pair[0]), (self._scene, stamp_ns, pair[1])]


class _NoLog:
    """A RunLogger that keeps nothing (for load_kernels)."""

    def channel(self, *args: object) -> int:
        return 0

    def write_records(self, *args: object) -> None:
        pass


def load_kernels() -> None:
    """Import what a log writer needs and load its compiled kernels (the records of both
    encodings, the 3D scene's, the message indexes'), as a Recorder and a RunLogger would on
    their first use, so that a writer started ahead of its run does this before it is told
    what to write."""
    from types import SimpleNamespace

    from orchestrator.log.mcap_writer import RunLogger

    plant = SimpleNamespace(
        name="plant",
        outputs=[f"X[{i}]" for i in range(1, 7)] + [f"T[{i}]" for i in range(1, 9)],
        geometry="feasible",
        column=3,
    )
    for encoding in LOG_ENCODINGS:
        Recorder(cast("RunLogger", _NoLog()), {"plant": plant}, 5e-4, 1, encoding)
    one = np.zeros(1, dtype=np.int64)
    RunLogger._message_indexes(0, one, one, one)
