"""The log reader that goes by the message indexes, in numpy: it takes a protobuf log as the
recorder or the mcap package writes it, with the arrays of the message-by-message reader, and
leaves to the compiled reader every file it cannot prove it reads whole (then read_run still
gives those arrays)."""

from __future__ import annotations

import contextlib
import dataclasses
import struct
import subprocess
import sys

import numpy as np
import pytest
from mcap.writer import CompressionType

from orchestrator.cosim.run import run_scenario
from orchestrator.cosim.scenario import load_scenario
from orchestrator.log.indexed import read_indexed
from orchestrator.log.reader import RunData, read_run, read_run_by_message
from tests.orchestrator.conftest import short_scenario
from tests.orchestrator.test_log_scan import _protobuf_log, assert_same

MESSAGE_INDEX = 0x07


def _logged(built_fmus, folder, stop_time_s: float, encoding: str):
    """The log of a short paper-6dof run in ``encoding``."""
    scenario = load_scenario(short_scenario(folder, "paper-6dof", built_fmus, stop_time_s))
    path = folder / "run.mcap"
    with contextlib.suppress(Exception):
        run_scenario(dataclasses.replace(scenario, log_encoding=encoding), path)
    return path


@pytest.fixture(scope="module")
def protobuf_log(built_fmus, tmp_path_factory):
    return _logged(built_fmus, tmp_path_factory.mktemp("indexed"), 0.2, "protobuf")


@pytest.fixture(scope="module")
def json_log(built_fmus, tmp_path_factory):
    return _logged(built_fmus, tmp_path_factory.mktemp("indexed-json"), 0.05, "json")


def test_a_runs_protobuf_log_reads_by_its_indexes_as_message_by_message(protobuf_log):
    bulk = read_indexed(protobuf_log, "/foxglove")
    assert bulk is not None
    by_message = read_run_by_message(protobuf_log)
    assert bulk[3] and len(by_message.topics) >= 7
    assert_same(RunData(*bulk), by_message)
    for fields in bulk[0].values():
        assert all(v.flags.c_contiguous and v.dtype == np.float64 for v in fields.values())


def test_reading_a_log_does_not_start_numba(protobuf_log):
    """The point of this reader: a process that reads a log and computes its metrics, as
    `wdpr-cosim report --no-figures` does, never imports numba."""
    probe = (
        "import sys\n"
        "from pathlib import Path\n"
        "from orchestrator.log.reader import read_run\n"
        "from orchestrator.report.metrics import compute_metrics\n"
        f"metrics = compute_metrics(read_run(Path({str(protobuf_log)!r})))\n"
        "assert metrics['claims']['verdicts']\n"
        "print('numba' in sys.modules)\n"
    )
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "False"


def test_a_json_log_is_left_to_the_compiled_reader(json_log):
    assert read_indexed(json_log, "/foxglove") is None
    assert_same(read_run(json_log), read_run_by_message(json_log))


@pytest.mark.parametrize(
    "compression", [CompressionType.ZSTD, CompressionType.LZ4, CompressionType.NONE]
)
def test_the_mcap_writers_protobuf_log_reads_by_its_indexes(tmp_path, compression):
    """Another writer (the mcap package's), small chunks, messages out of time order, and two
    topics with their schema and channel records inside the chunks."""
    from orchestrator.log.protobuf_schemas import signal_schema

    state = signal_schema("/plant/state", {"X": 3})
    output = signal_schema("/controller/output", {"tau": 2, "saturated": 0})
    messages = []
    for k in range(50):
        t = 0.01 * (50 - k)
        messages.append(("/plant/state", state, t, state.encode(t, {"X": [k, -k, 0.5]})))
        if k % 2:
            payload = output.encode(t, {"tau": [k, 2 * k], "saturated": 0.0})
            messages.append(("/controller/output", output, t, payload))
    path = tmp_path / "other.mcap"
    _protobuf_log(path, messages, compression)
    bulk = read_indexed(path, "/foxglove")
    assert bulk is not None
    assert_same(RunData(*bulk), read_run_by_message(path))
    assert np.all(np.diff(bulk[0]["/plant/state"]["t"]) > 0)
    assert bulk[0]["/controller/output"]["tau"].shape == (25, 2)


def test_messages_of_another_layout_are_left_to_the_compiled_reader(tmp_path):
    """google.protobuf's own bytes leave out a zero scalar: one message of another length."""
    from orchestrator.log.protobuf_schemas import message_class, signal_schema

    schema = signal_schema("/controller/output", {"tau": 2, "saturated": 0})
    cls = message_class(schema.name, schema.data)
    messages = [
        (
            "/controller/output",
            schema,
            0.1 * k,
            schema.encode(0.1 * k, {"tau": [k, k], "saturated": 1.0}),
        )
        for k in range(1, 20)
    ]
    messages[7] = (*messages[7][:3], cls(t=0.8, tau=[8, 8], saturated=0.0).SerializeToString())
    path = tmp_path / "layouts.mcap"
    _protobuf_log(path, messages)
    assert read_indexed(path, "/foxglove") is None
    run, by_message = read_run(path), read_run_by_message(path)
    assert_same(run, by_message)
    assert run.topics["/controller/output"]["saturated"][7] == 0.0


def _index_entries(data: bytes) -> list[tuple[int, int, int]]:
    """(channel id, file position of the entry's offset, offset) of every message index entry."""
    out, i = [], 8
    while i + 9 <= len(data):
        opcode, (length,) = data[i], struct.unpack_from("<Q", data, i + 1)
        if opcode == MESSAGE_INDEX:
            (channel_id,) = struct.unpack_from("<H", data, i + 9)
            (size,) = struct.unpack_from("<I", data, i + 11)
            for at in range(i + 15, i + 15 + size, 16):
                out.append((channel_id, at + 8, struct.unpack_from("<Q", data, at + 8)[0]))
        i += 9 + length
    return out


@pytest.mark.parametrize("wrong", ["another channel's message", "the same message twice"])
def test_an_index_that_does_not_list_every_message_once_is_left_to_the_compiled_reader(
    protobuf_log, tmp_path, wrong
):
    data = bytearray(protobuf_log.read_bytes())
    entries = _index_entries(bytes(data))
    channel, at, _ = entries[0]
    if wrong == "another channel's message":
        offset = next(o for c, _, o in entries if c != channel)
    else:  # the next entry of the same channel points at the first's message
        offset = entries[0][2]
        at = next(a for c, a, _ in entries[1:] if c == channel)
    struct.pack_into("<Q", data, at, offset)
    path = tmp_path / "wrong-index.mcap"
    path.write_bytes(bytes(data))
    assert read_indexed(path, "/foxglove") is None
    assert_same(read_run(path), read_run_by_message(path))


def test_a_log_cut_inside_its_indexes_is_read_whole_by_the_compiled_reader(protobuf_log, tmp_path):
    """The chunk before the cut lacks the index of one channel's messages."""
    data = protobuf_log.read_bytes()
    entries = _index_entries(data)
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: entries[len(entries) // 2][1] + 4])  # inside a MessageIndex record
    assert read_indexed(cut, "/foxglove") is None
    run = read_run(cut)
    assert not run.complete
    assert_same(run, read_run_by_message(cut))
