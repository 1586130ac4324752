"""The bulk log reader gives the arrays of the message-by-message one: on a run's log, on the
same log cut short, and on a log whose messages do not share one layout."""

from __future__ import annotations

import contextlib
import dataclasses
import struct

import numpy as np
import orjson
import pytest
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from orchestrator.cosim.run import run_scenario
from orchestrator.cosim.scenario import load_scenario
from orchestrator.log.reader import read_run, read_run_by_message
from orchestrator.log.scan import read_topics
from tests.orchestrator.conftest import short_scenario


def assert_same(a, b):
    assert a.complete == b.complete and a.metadata == b.metadata and a.attachments == b.attachments
    assert set(a.topics) == set(b.topics)
    for topic, fields in b.topics.items():
        assert set(a.topics[topic]) == set(fields), topic
        for name, values in fields.items():
            np.testing.assert_array_equal(a.topics[topic][name], values, err_msg=f"{topic} {name}")


@pytest.fixture(scope="module", params=["protobuf", "json"])
def logged(request, built_fmus, tmp_path_factory):
    folder = tmp_path_factory.mktemp("scan")
    scenario = load_scenario(
        short_scenario(folder, "paper-6dof-literal", built_fmus, stop_time_s=0.2)
    )
    scenario = dataclasses.replace(scenario, log_encoding=request.param)
    path = folder / "run.mcap"
    with contextlib.suppress(Exception):
        run_scenario(scenario, path)
    with open(path, "rb") as f:
        encodings = {c.message_encoding for c in make_reader(f).get_summary().channels.values()}
    assert encodings == {request.param}
    return path


def test_bulk_reading_equals_reading_message_by_message(logged):
    assert read_topics(logged, "/foxglove") is not None  # the bulk path took it
    assert_same(read_run(logged), read_run_by_message(logged))


@pytest.mark.parametrize("keep", [0.3, 0.6, 0.95])
def test_a_log_cut_short_reads_the_same_both_ways(logged, tmp_path, keep):
    data = logged.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * keep)])
    bulk, by_message = read_run(cut), read_run_by_message(cut)
    assert not bulk.complete
    assert_same(bulk, by_message)


@pytest.mark.parametrize(
    "compression", [CompressionType.ZSTD, CompressionType.LZ4, CompressionType.NONE]
)
def test_another_writers_file_and_messages_of_other_layouts_read_the_same(tmp_path, compression):
    """The mcap package's own writer; a boolean in one message of a topic makes the bulk reader
    fall back to one call a message for that topic alone."""
    path = tmp_path / "odd.mcap"
    with open(path, "wb") as f:
        writer = Writer(f, compression=compression, chunk_size=200)
        writer.start()
        schema = writer.register_schema("s", "jsonschema", b"{}")
        plain = writer.register_channel("/plain", "json", schema)
        odd = writer.register_channel("/odd", "json", schema)
        for k in range(40):
            t = 0.01 * (40 - k)  # written out of time order: the reader sorts
            writer.add_message(
                plain,
                int(t * 1e9),
                orjson.dumps({"t": t, "a": [k, 2.5], "b": None if k == 3 else -k}),
                int(t * 1e9),
            )
            value = True if k == 39 else float(k)  # a boolean in one message: this topic falls back
            writer.add_message(odd, int(t * 1e9), orjson.dumps({"t": t, "a": value}), int(t * 1e9))
        writer.finish()
    data = read_topics(path, "/foxglove")
    assert data is not None
    by_message = read_run_by_message(path)
    np.testing.assert_array_equal(data[0]["/plain"]["a"], by_message.topics["/plain"]["a"])
    # null read as NaN
    np.testing.assert_array_equal(data[0]["/plain"]["b"], by_message.topics["/plain"]["b"])
    assert np.isnan(data[0]["/plain"]["b"]).sum() == 1
    assert np.all(np.diff(data[0]["/plain"]["t"]) > 0)
    np.testing.assert_array_equal(data[0]["/odd"]["a"], by_message.topics["/odd"]["a"])
    assert data[0]["/odd"]["a"][0] == 1.0  # the True, first in time


def _protobuf_log(path, messages, compression=CompressionType.ZSTD):
    """A log of the mcap package's own writer: (topic, schema, t, payload) messages, the
    schemas of orchestrator.log.protobuf_schemas."""
    with open(path, "wb") as f:
        writer = Writer(f, compression=compression, chunk_size=300)
        writer.start()
        channels = {}
        for topic, schema, t, payload in messages:
            if topic not in channels:
                schema_id = writer.register_schema(schema.name, "protobuf", schema.data)
                channels[topic] = writer.register_channel(topic, "protobuf", schema_id)
            writer.add_message(channels[topic], int(t * 1e9), payload, int(t * 1e9))
        writer.finish()


def test_protobuf_messages_as_google_protobuf_writes_them_read_the_same_in_bulk(tmp_path):
    """Zero scalars left out, fields in another order, an unpacked vector, an unknown field:
    wire format that any protobuf writer may produce, read in bulk all the same."""
    from orchestrator.log.protobuf_schemas import field_tag, message_class, signal_schema

    schema = signal_schema("/controller/output", {"tau": 3, "saturated": 0})
    cls = message_class(schema.name, schema.data)
    messages = []
    for k in range(60):
        t = 0.01 * (60 - k)  # out of time order: the reader sorts
        if k % 3 == 0:  # google.protobuf's own bytes: saturated = 0 left out
            payload = cls(t=t, tau=[k, -k, 0.5], saturated=float(k % 2)).SerializeToString()
        elif k % 3 == 1:  # ours, then an unknown varint field and an unknown string field
            payload = schema.encode(t, {"tau": [k, -k, 0.5], "saturated": 1.0}) + (
                field_tag(9, 0) + b"\x96\x01" + field_tag(10, 2) + b"\x03abc"
            )
        else:  # tau unpacked (one fixed64 a value) and after saturated
            payload = (
                field_tag(3, 1)
                + struct.pack("<d", 1.0)
                + field_tag(1, 1)
                + struct.pack("<d", t)
                + b"".join(field_tag(2, 1) + struct.pack("<d", v) for v in (k, -k, 0.5))
            )
        messages.append(("/controller/output", schema, t, payload))
    path = tmp_path / "protobuf.mcap"
    _protobuf_log(path, messages)
    data = read_topics(path, "/foxglove")
    assert data is not None
    topic = data[0]["/controller/output"]
    by_message = read_run_by_message(path).topics["/controller/output"]
    for name in ("t", "tau", "saturated"):
        np.testing.assert_array_equal(topic[name], by_message[name], err_msg=name)
    assert np.all(np.diff(topic["t"]) > 0) and topic["tau"].shape == (60, 3)
    k = 60 - np.rint(topic["t"] / 0.01).astype(int)
    np.testing.assert_array_equal(topic["tau"][:, 1], -k)
    np.testing.assert_array_equal(topic["saturated"], np.where(k % 3 == 0, k % 2, 1.0))


def test_a_protobuf_message_the_bulk_pass_cannot_take_makes_its_topic_fall_back(tmp_path):
    """A varint where the schema has the double t: google.protobuf keeps it as an unknown field
    (t reads 0), and so does the bulk reader, through google.protobuf, for that topic alone: a
    second topic in the same chunks stays in the compiled pass, with the same arrays."""
    from orchestrator.log import scan_protobuf
    from orchestrator.log.protobuf_schemas import field_tag, signal_schema

    schema = signal_schema("/plant/state", {"X": 3})
    other = signal_schema("/controller/output", {"tau": 2, "saturated": 0})
    messages = []
    for k in range(1, 10):
        messages.append(
            ("/plant/state", schema, 0.1 * k, schema.encode(0.1 * k, {"X": [k, k, -k]}))
        )
        messages.append(
            (
                "/controller/output",
                other,
                0.1 * k,
                other.encode(0.1 * k, {"tau": [k, 2 * k], "saturated": 1.0}),
            )
        )
    odd = messages[8]  # /plant/state at k = 5
    messages[8] = (*odd[:3], field_tag(1, 0) + b"\x05" + odd[3][9:])
    path = tmp_path / "odd.mcap"
    _protobuf_log(path, messages)
    fell_back = []
    original = scan_protobuf.ProtobufTopic.fall_back

    def recorded(topic):
        fell_back.append(topic._class.DESCRIPTOR.full_name)
        original(topic)

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(scan_protobuf.ProtobufTopic, "fall_back", recorded)
        bulk = read_topics(path, "/foxglove")
    assert bulk is not None
    assert fell_back == [schema.name]
    by_message = read_run_by_message(path).topics
    for topic, names in (("/plant/state", ("t", "X")), ("/controller/output", ("t", "tau"))):
        for name in names:
            np.testing.assert_array_equal(bulk[0][topic][name], by_message[topic][name])
    assert bulk[0]["/plant/state"]["t"][0] == 0.0  # the message whose t is not a double
    np.testing.assert_array_equal(bulk[0]["/plant/state"]["X"][0], [5, 5, -5])
    np.testing.assert_array_equal(bulk[0]["/controller/output"]["tau"][:, 1], 2 * np.arange(1, 10))


def test_the_compiled_pass_decodes_each_topic_into_its_rows_and_stops_a_topic_at_its_odd_message():
    """decode_messages on its own: two topics interleaved, and a third channel it skips; the
    first topic's message 4 has a varint t, so that topic stops there and the others go on."""
    from orchestrator.log.protobuf_schemas import field_tag, signal_schema
    from orchestrator.log.scan_protobuf import decode_messages

    state = signal_schema("/plant/state", {"X": 3})
    output = signal_schema("/controller/output", {"tau": 2})
    records, slots = [], []
    for k in range(1, 10):
        payload = state.encode(0.1 * k, {"X": [k, k, -k]})
        if k == 5:
            payload = field_tag(1, 0) + b"\x05" + payload[9:]
        records += [payload, output.encode(0.2 * k, {"tau": [k, -k]}), b"\x0a\x00"]
        slots += [0, 1, -1]
    records = [b"\0" * 22 + r for r in records]  # 22 bytes of record head before each
    lengths = np.array([len(r) for r in records])
    starts = np.concatenate(([0], np.cumsum(lengths)[:-1]))
    column_of = np.array([[-1, 0, 1], [-1, 0, 1]])  # t, then X or tau
    size_of = np.array([[0, 1, 3], [0, 1, 2]])
    widths, first = np.array([4, 3]), np.array([0, 9 * 4])
    out, failed = np.zeros(9 * 4 + 9 * 3), np.full(2, -1)
    buf = np.frombuffer(b"".join(records), np.uint8)
    decode_messages(
        buf,
        starts,
        lengths,
        np.array(slots),
        column_of,
        size_of,
        first,
        widths,
        out.view(np.uint8),
        failed,
    )
    assert failed.tolist() == [3 * 4, -1]  # message 12: k = 5's state
    state_rows, output_rows = out[:36].reshape(9, 4), out[36:].reshape(9, 3)
    np.testing.assert_array_equal(state_rows[0], [0.1, 1, 1, -1])
    np.testing.assert_array_equal(state_rows[3], [0.4, 4, 4, -4])
    k = np.arange(1, 10)
    np.testing.assert_array_equal(output_rows, np.column_stack((0.2 * k, k, -k)))
