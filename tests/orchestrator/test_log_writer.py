"""The log writer's fast paths write what the plain ones would: the same MCAP bytes as the mcap
library's add_message and chunk finalisation, the same JSON text as orjson of each message on
its own, protobuf messages that google.protobuf reads back to every value, bit for bit."""

from __future__ import annotations

import struct

import numpy as np
import orjson
import pytest
from mcap.reader import make_reader
from mcap.records import MessageIndex
from mcap.stream_reader import StreamReader

from orchestrator.log.mcap_writer import CHUNK_SIZE_BYTES, OPTIONS, RunLogger
from orchestrator.log.recorder import FOXGLOVE_PERIOD_S, GROUPS, Recorder
from orchestrator.log.writer_process import LoggedComponent


def _write(path, fast: bool, messages, batches, compression="zstd", library_levels=True) -> bytes:
    with RunLogger(
        path,
        {"run": {"scenario": "x"}},
        {"x.toml": ("application/toml", b"a = 1")},
        compression,
        library_levels,
    ) as log:
        assert log.fast, (
            "the installed mcap Writer lacks what write_many needs: messages take add_message"
        )
        log.fast = fast
        channels = [log.channel(f"/topic{i}", f"schema{i}", b"{}") for i in range(3)]
        start = 0
        for i, n in enumerate(batches):
            log.write_many(
                [(channels[c], t_ns, data) for c, t_ns, data in messages[start : start + n]]
            )
            start += n
            if i == len(batches) // 2:
                log.metadata("middle", {"i": str(i)})
    return path.read_bytes()


def _messages():
    rng = np.random.default_rng(3)
    # several chunks, times out of order within a chunk, messages of many sizes, one larger than a chunk
    messages = [
        (
            int(rng.integers(3)),
            int(rng.integers(0, 10**12)),
            bytes(rng.integers(32, 127, int(rng.integers(0, 3000)), dtype=np.uint8)),
        )
        for _ in range(1500)
    ]
    messages.insert(700, (1, 5, b"x" * (CHUNK_SIZE_BYTES + 10)))
    # batches that cross chunk boundaries
    batches = [1] * 20 + [400, 7, 0, 300, 1] + [50] * 14 + [len(messages) - 1428]
    assert sum(batches) == len(messages)
    return messages, batches


def _read_back(path):
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        read = [
            (m.log_time, m.publish_time, m.data)
            for _, _, m in reader.iter_messages(log_time_order=False)
        ]
    return summary, read


@pytest.mark.parametrize("compression", ["zstd", "lz4"])
def test_write_many_and_close_chunk_write_the_bytes_of_the_mcap_writers_add_message(
    tmp_path, compression
):
    messages, batches = _messages()
    # at the Writer's own levels (zstd 3, lz4's default)
    fast = _write(tmp_path / "fast.mcap", True, messages, batches, compression)
    assert fast == _write(tmp_path / "plain.mcap", False, messages, batches, compression)
    summary, read = _read_back(tmp_path / "fast.mcap")
    assert len(summary.chunk_indexes) > 3
    assert {c.compression for c in summary.chunk_indexes} == {compression}
    assert read == [(t, t, d) for _, t, d in messages]


def _message_indexes(path):
    with open(path, "rb") as f:
        return [
            r for r in StreamReader(f, validate_crcs=True).records if isinstance(r, MessageIndex)
        ]


@pytest.mark.parametrize("compression", ["zstd", "lz4"])
def test_chunks_at_our_compression_levels_hold_the_same_messages_and_indexes(tmp_path, compression):
    messages, batches = _messages()
    ours = _write(tmp_path / "ours.mcap", True, messages, batches, compression, False)
    library = _write(tmp_path / "library.mcap", False, messages, batches, compression)
    assert ours != library  # the level is applied
    summary, read = _read_back(tmp_path / "ours.mcap")
    assert read == [(t, t, d) for _, t, d in messages]
    # CRCs checked too
    assert _message_indexes(tmp_path / "ours.mcap") == _message_indexes(tmp_path / "library.mcap")
    # each chunk index points at its MessageIndex records
    with open(tmp_path / "ours.mcap", "rb") as f:
        for chunk in summary.chunk_indexes:
            for channel_id, offset in chunk.message_index_offsets.items():
                f.seek(offset)
                assert f.read(1) == b"\x07"
                f.seek(offset + 9)
                assert int.from_bytes(f.read(2), "little") == channel_id


class _Captured:
    """A RunLogger stand-in that keeps what it is given."""

    def __init__(self):
        self.messages, self.topics, self.schemas = [], {}, {}

    def channel(self, topic, schema_name, schema, schema_encoding="jsonschema", encoding="json"):
        self.topics[len(self.topics)] = topic
        self.schemas[topic] = (schema_name, schema, schema_encoding, encoding)
        return len(self.topics) - 1

    def write_records(self, records, channels, times_ns, ends):
        """Decodes each Message record on its own, and checks it against the arrays beside it."""
        data, start = records.tobytes(), 0
        for channel, t_ns, end in zip(
            channels.tolist(), times_ns.tolist(), ends.tolist(), strict=True
        ):
            opcode, length, channel_id, sequence, log_time, publish_time = struct.unpack_from(
                "<BQHIQQ", data, start
            )
            assert (opcode, length, sequence, channel_id, log_time, publish_time) == (
                5,
                end - start - 9,
                0,
                channel,
                t_ns,
                t_ns,
            )
            self.messages.append((self.topics[channel], t_ns, data[start + 31 : end]))
            start = end
        assert start == len(data)


def _components(plant_geometry=None):
    names = {
        "trajectory": [f"{f}[{i}]" for f in ("Xd", "dXd", "ddXd") for i in range(1, 7)],
        "controller": [f"tau[{i}]" for i in range(1, 9)]
        + [f"e[{i}]" for i in range(1, 7)]
        + ["saturated", "weight_norm"],
        "plant": [f"{f}[{i}]" for f in ("X", "dX") for i in range(1, 7)]
        + [f"T[{i}]" for i in range(1, 9)]
        + ["n_slack"],
    }
    comps, column = {}, 3
    for name, outputs in names.items():
        comps[name] = LoggedComponent(
            name, outputs, plant_geometry if name == "plant" else None, column
        )
        column += len(outputs)
    return comps, column


def _foxglove_messages(plant, row, stamp):
    """The 3D view's two messages of a row, each built on its own, as dicts."""
    from orchestrator.log.foxglove import frame_transform, scene_update
    from wdpr.attitude import rotation_matrix
    from wdpr.geometry import load_geometry
    from wdpr.kinematics import wire_vectors

    geometry = load_geometry(plant.geometry)
    pose = row[[plant.column + plant.outputs.index(f"X[{i}]") for i in range(1, 7)]]
    tensions = row[[plant.column + plant.outputs.index(f"T[{i}]") for i in range(1, 9)]]
    if not np.all(np.isfinite(pose)):
        return []
    rotation = rotation_matrix(*pose[3:])
    ends = pose[:3] + wire_vectors(geometry.frame_points_m, geometry.platform_points_m, pose)[0]
    return [
        ("/foxglove/end_effector", int(round(stamp * 1e9)), frame_transform(stamp, pose, rotation)),
        (
            "/foxglove/wires",
            int(round(stamp * 1e9)),
            scene_update(stamp, geometry.frame_points_m, ends, tensions),
        ),
    ]


def _expected(comps, block, step_s, log_every):
    """Each message built on its own, as a dict of its values (topic, log time in ns, dict)."""
    out = []
    for row in block:
        k, t, initial = int(row[0]), float(row[1]), bool(row[2])
        if not initial and k % log_every:
            continue
        for g in GROUPS:
            comp = comps.get(g.component)
            if comp is None or (initial and not g.at_end):
                continue
            stamp = t if initial or not g.at_end else t + step_s
            message = {"t": stamp}
            for f in g.fields:
                if f in comp.outputs:
                    message[f] = float(row[comp.column + comp.outputs.index(f)])
                else:
                    cols = [
                        comp.column + i for i, n in enumerate(comp.outputs) if n.startswith(f + "[")
                    ]
                    if cols:
                        message[f] = row[cols]
            if len(message) > 1:
                out.append((g.topic, int(round(stamp * 1e9)), message))
        if comps["plant"].geometry and (initial or k % round(FOXGLOVE_PERIOD_S / step_s) == 0):
            out += _foxglove_messages(comps["plant"], row, t if initial else t + step_s)
    return out


def _block(plant_geometry):
    """200 rows of numbers of every size, NaN and infinities among them, after the state
    before the first step."""
    comps, width = _components(plant_geometry)
    rng = np.random.default_rng(7)
    block = rng.normal(size=(200, width)) * 10.0 ** rng.integers(-300, 300, size=(200, width))
    if plant_geometry:  # poses a 3D view can draw, and one it cannot
        block[:, 37:43] = rng.normal(size=(200, 6)) * 0.1
        block[80, 39] = np.nan
    block.flat[rng.integers(0, block.size, 40)] = [
        np.nan,
        np.inf,
        -np.inf,
        0.0,
        -0.0,
        5e-324,
        1e308,
        -1.5,
    ] * 5
    k = np.arange(200)
    block[:, 0], block[:, 1], block[:, 2] = k, k * 5e-4, 0.0
    block[0, 2] = 1.0  # the state before the first step, then step 0 at the same t
    return comps, np.vstack([block[:1], block])


@pytest.mark.parametrize("log_every, plant_geometry", [(1, None), (3, None), (1, "feasible")])
def test_a_block_is_written_as_orjson_writes_each_of_its_messages(log_every, plant_geometry):
    comps, block = _block(plant_geometry)
    log = _Captured()
    Recorder(log, comps, 5e-4, log_every, "json").record_block(block)
    expected = [
        (topic, t_ns, orjson.dumps(message, option=OPTIONS))
        for topic, t_ns, message in _expected(comps, block, 5e-4, log_every)
    ]
    assert len(log.messages) == len(expected) > 0
    assert log.messages == expected
    if plant_geometry:
        # rows 0 (twice), 40, 120, 160
        assert sum(topic.startswith("/foxglove") for topic, _, _ in log.messages) == 2 * 5


def _bits(values) -> np.ndarray:
    return np.asarray(values, dtype=np.float64).reshape(-1).view(np.uint64)


def _check_foxglove(topic, data, expected):
    """A protobuf Foxglove message holds what the JSON one built on its own holds."""
    from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
    from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate

    def xyz(v, keys="xyz"):
        return [getattr(v, k) for k in keys]

    if topic == "/foxglove/end_effector":
        m = FrameTransform.FromString(data)
        assert (m.timestamp.seconds, m.timestamp.nanos) == tuple(expected["timestamp"].values())
        assert (m.parent_frame_id, m.child_frame_id) == ("world", "end_effector")
        assert xyz(m.translation) == list(expected["translation"].values())
        assert xyz(m.rotation, "xyzw") == list(expected["rotation"].values())
        return
    entity, want = SceneUpdate.FromString(data).entities[0], expected["entities"][0]
    assert (entity.timestamp.seconds, entity.timestamp.nanos) == tuple(want["timestamp"].values())
    assert (entity.frame_id, entity.id) == ("world", "wdpr")
    for line, w in zip(entity.lines, want["lines"], strict=True):
        assert [xyz(p) for p in line.points] == [list(p.values()) for p in w["points"]]
        assert np.array_equal(xyz(line.color, "rgba"), list(w["color"].values()), equal_nan=True)
        assert (line.thickness, line.scale_invariant) == (w["thickness"], True)
    assert [xyz(s.pose.position) for s in entity.spheres] == [
        list(s["pose"]["position"].values()) for s in want["spheres"]
    ]


@pytest.mark.parametrize("log_every, plant_geometry", [(1, None), (3, None), (1, "feasible")])
def test_a_block_is_written_in_protobuf_with_every_value_of_each_message_bit_for_bit(
    log_every, plant_geometry
):
    from orchestrator.log.protobuf_schemas import message_class

    comps, block = _block(plant_geometry)
    log = _Captured()
    Recorder(log, comps, 5e-4, log_every, "protobuf").record_block(block)
    expected = _expected(comps, block, 5e-4, log_every)
    assert [(topic, t_ns) for topic, t_ns, _ in log.messages] == [
        (topic, t_ns) for topic, t_ns, _ in expected
    ]
    for (topic, _, data), (_, _, want) in zip(log.messages, expected, strict=True):
        name, schema, schema_encoding, encoding = log.schemas[topic]
        assert (schema_encoding, encoding) == ("protobuf", "protobuf")
        if topic.startswith("/foxglove"):
            _check_foxglove(topic, data, want)
            continue
        message = message_class(name, schema).FromString(data)
        assert [f.name for f in message.DESCRIPTOR.fields] == list(want)
        for field, value in want.items():
            assert np.array_equal(_bits(getattr(message, field)), _bits(value)), (topic, field)
    if plant_geometry:
        assert sum(topic.startswith("/foxglove") for topic, _, _ in log.messages) == 2 * 5


def test_the_wire_scene_draws_each_wire_from_frame_to_platform_coloured_by_tension():
    from orchestrator.log.foxglove import TENSION_FULL_SCALE_N, scene_update

    frame = np.arange(24, dtype=float).reshape(8, 3)
    platform = -frame
    tensions = np.array([0.0, 25.0, 50.0, 100.0, 250.0, -3.0, np.nan, 75.0])
    entity = orjson.loads(
        orjson.dumps(scene_update(1.25, frame, platform, tensions), option=OPTIONS)
    )["entities"][0]
    assert entity["timestamp"] == {"sec": 1, "nsec": 250_000_000}
    assert [line["points"] for line in entity["lines"]] == [
        [dict(zip("xyz", b, strict=True)), dict(zip("xyz", a, strict=True))]
        for b, a in zip(frame.tolist(), platform.tolist(), strict=True)
    ]
    red = [line["color"]["r"] for line in entity["lines"]]
    assert (
        red[:6] == [0.0, 0.25, 0.5, 1.0, 1.0, 0.0]
        and red[6] is None
        and red[7] == 75.0 / TENSION_FULL_SCALE_N
    )
    assert all(
        line["color"]["b"] == (None if r is None else 1.0 - r)
        for line, r in zip(entity["lines"], red, strict=True)
    )
    assert [s["pose"]["position"] for s in entity["spheres"]] == [
        dict(zip("xyz", b, strict=True)) for b in frame.tolist()
    ]


@pytest.mark.parametrize("t_s", [0.0, 1.25, 2.9999999996, 1234.5678901234])
def test_the_scene_template_writes_the_bytes_orjson_writes_for_the_scene(t_s):
    from orchestrator.log.foxglove import SceneText, scene_update

    rng = np.random.default_rng(int(t_s * 1e3))
    frame = rng.normal(size=(8, 3))
    attachments = rng.normal(size=(8, 3)) * 10.0 ** rng.integers(-8, 8, size=(8, 3))
    tensions = np.array([0.0, 25.0, 50.0, 1e9, -3.0, np.nan, np.inf, 75.123456789])
    assert SceneText(frame, OPTIONS)(t_s, attachments, tensions) == orjson.dumps(
        scene_update(t_s, frame, attachments, tensions), option=OPTIONS
    )


@pytest.mark.parametrize("t_s", [0.0, 1.25, 2.9999999996, 1234.5678901234])
def test_the_protobuf_scene_template_writes_the_bytes_google_protobuf_writes(t_s):
    """Zeros included: the template writes them, google.protobuf leaves them out, and both
    read back to the same message."""
    from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate

    from orchestrator.log.foxglove import ProtobufScene

    rng = np.random.default_rng(int(t_s * 1e3))
    frame = rng.normal(size=(8, 3))
    scene = ProtobufScene(frame)
    attachments = rng.normal(size=(8, 3)) * 10.0 ** rng.integers(-8, 8, size=(8, 3))
    attachments[2] = 0.0
    tensions = np.array([0.0, 25.0, 50.0, 1e9, -3.0, 100.0, np.inf, 75.123456789])
    fast = SceneUpdate.FromString(scene.scene(t_s, attachments, tensions))
    slow = scene.scene_message(t_s, attachments, tensions)
    assert fast == slow
    assert fast.SerializeToString() == slow.SerializeToString()
    assert scene.scene(t_s, attachments, tensions) != slow.SerializeToString()  # its zeros


@pytest.mark.parametrize("t_s", [0.0, 1.25, 2.9999999996, 1234.5678901234])
def test_the_protobuf_transform_template_gives_the_message_google_protobuf_gives(t_s):
    from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform

    from orchestrator.log.foxglove import ProtobufScene
    from wdpr.attitude import rotation_matrix

    rng = np.random.default_rng(int(t_s * 1e3) + 1)
    scene = ProtobufScene(rng.normal(size=(8, 3)))
    pose = rng.normal(size=6)
    pose[1] = 0.0  # a zero, which google.protobuf leaves out and the template writes
    R = rotation_matrix(*pose[3:])
    fast = FrameTransform.FromString(scene.transform(t_s, pose, R))
    slow = scene.transform_message(t_s, pose, R)
    assert fast == slow and fast.child_frame_id == "end_effector"
    assert fast.SerializeToString() == slow.SerializeToString()
