"""The bulk log reader gives the arrays of the message-by-message one: on a run's log, on the
same log cut short, and on a log whose messages do not share one layout."""

from __future__ import annotations

import contextlib

import numpy as np
import orjson
import pytest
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


@pytest.fixture(scope="module")
def logged(built_fmus, tmp_path_factory):
    folder = tmp_path_factory.mktemp("scan")
    scenario = load_scenario(
        short_scenario(folder, "paper-6dof-literal", built_fmus, stop_time_s=0.2)
    )
    path = folder / "run.mcap"
    with contextlib.suppress(Exception):
        run_scenario(scenario, path)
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
