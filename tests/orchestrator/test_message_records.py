"""The compiled pieces of the log writer, each against a plain-Python reading of the same bytes."""

from __future__ import annotations

import itertools
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import orjson
import pytest

from orchestrator.log.mcap_writer import OPTIONS
from orchestrator.log.message_records import Templates, number_spans


def _orjson_text(values: np.ndarray) -> np.ndarray:
    return np.frombuffer(orjson.dumps(values, option=OPTIONS), dtype=np.uint8)


def test_number_spans_finds_every_number_of_a_block_as_orjson_wrote_it():
    rng = np.random.default_rng(11)
    values = rng.normal(size=(9, 13)) * 10.0 ** rng.integers(-310, 308, size=(9, 13))
    values.flat[::7] = [
        np.nan,
        np.inf,
        -np.inf,
        -0.0,
        5e-324,
        -1.7976931348623157e308,
        1.0,
        0.1,
        -2.5,
        12345678.0,
        1e16,
        1e-7,
        3.0,
        4.0,
        5.0,
        6.0,
        7.0,
    ][: len(values.flat[::7])]
    text = _orjson_text(values)
    starts, ends = np.empty(values.size, dtype=np.int64), np.empty(values.size, dtype=np.int64)
    assert number_spans(text, starts, ends) == values.size
    expected = [n for row in text.tobytes()[2:-2].split(b"],[") for n in row.split(b",")]
    assert [text[a:b].tobytes() for a, b in zip(starts, ends, strict=True)] == expected


def test_number_spans_reports_more_numbers_than_room():
    text = _orjson_text(np.ones((2, 3)))
    starts, ends = np.empty(5, dtype=np.int64), np.empty(5, dtype=np.int64)
    assert number_spans(text, starts, ends) == 6  # the caller compares with the count it expects


def test_templates_join_consecutive_columns_with_their_commas_into_one_op():
    templates = Templates()
    templates.add([b'{"t":', 1, b',"X":[', 4, b",", 5, b",", 6, b'],"n":', 9, b",", 11, b"}"])
    (ops, bounds, literals, literal_bounds), _most = templates.arrays()
    pool = [literals[a:b].tobytes() for a, b in itertools.pairwise(literal_bounds)]
    readable = [pool[-first - 1] if first < 0 else (first, last) for first, last in ops.tolist()]
    assert readable == [
        b'{"t":',
        (1, 1),
        b',"X":[',
        (4, 6),
        b'],"n":',
        (9, 9),
        b",",
        (11, 11),
        b"}",
    ]
    assert bounds.tolist() == [0, len(ops)]


_BLOCK_SCRIPT = """
import json, sys
import numpy as np
sys.path.insert(0, {tests!r})
from test_log_writer import _Captured, _components
from orchestrator.log.recorder import Recorder
comps, width = _components("feasible")
rng = np.random.default_rng(5)
block = rng.normal(size=(90, width)) * 0.1
block[:, 0], block[:, 1], block[:, 2] = np.arange(90), np.arange(90) * 5e-4, 0.0
log = _Captured()
Recorder(log, comps, 5e-4, 1, {encoding!r}).record_block(block)
print(json.dumps([(topic, t, data.hex()) for topic, t, data in log.messages]))
"""


@pytest.mark.parametrize("encoding", ["protobuf", "json"])
def test_the_writer_kernels_write_the_same_messages_compiled_and_as_plain_python(encoding):
    tests = str(Path(__file__).parent)
    runs = {}
    for jit in ("0", "1"):
        env = {**os.environ, "NUMBA_DISABLE_JIT": jit}
        out = subprocess.run(
            [sys.executable, "-c", _BLOCK_SCRIPT.format(tests=tests, encoding=encoding)],
            env=env,
            capture_output=True,
            text=True,
            timeout=300,
            cwd=Path(__file__).parents[2],
        )
        assert out.returncode == 0, out.stderr
        runs[jit] = json.loads(out.stdout)
    assert len(runs["0"]) == 90 * 5 + 2 * 3  # five groups a row, the 3D view at rows 0, 40 and 80
    assert runs["0"] == runs["1"]
