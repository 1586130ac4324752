"""The results table: one row per run, kept as one Parquet file (pyarrow) that is rewritten,
atomically, as runs finish (at most once a second, and at the end, also after Ctrl-C or an
error): the file is never half written, pandas and polars read it as it is, and a sweep whose
client is killed outright loses at most the last second's rows, which --resume runs again.
(Rewriting after every row cost the client 7-11 ms a row, taken from the workers on a 2-core
machine.)

Columns are the union of every row's keys, in order of first appearance. A swept value keeps
its type (int, float, string, bool); every other number is a float (NaN where a run has no
value), verdicts are booleans. Rewriting the whole file costs milliseconds for the hundreds of
rows a sweep has; an append-only dataset of one file per run would spare that but give readers
a folder instead of a file.
"""

from __future__ import annotations

import math
import os
import time
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

WRITE_EVERY_S = 1.0


class ResultsTable:
    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self.rows: list[dict[str, Any]] = []
        self._written_at = -float("inf")
        self._unwritten = 0

    def load(self) -> None:
        """The rows already in the file (for --resume)."""
        if self.path.exists():
            self.rows = pq.read_table(self.path).to_pylist()

    def run_ids(self) -> set[str]:
        return {str(r["run_id"]) for r in self.rows}

    def append(self, row: dict[str, Any]) -> None:
        """Add a row; the file is rewritten if the last write is a second old (see ``flush``)."""
        self.rows.append(row)
        self._unwritten += 1
        if time.monotonic() - self._written_at >= WRITE_EVERY_S:
            self.write()

    def flush(self) -> None:
        """Write the rows not yet in the file, if any."""
        if self._unwritten:
            self.write()

    def table(self) -> pa.Table:
        keys: dict[str, None] = {}
        for row in self.rows:
            keys.update(dict.fromkeys(row))
        columns = {}
        for key in keys:
            values = [row.get(key) for row in self.rows]
            present = [
                v for v in values if v is not None and not (isinstance(v, float) and math.isnan(v))
            ]
            if present and all(isinstance(v, bool) for v in present):
                columns[key] = pa.array(
                    [v if isinstance(v, bool) else None for v in values], type=pa.bool_()
                )
            elif present and all(isinstance(v, str) for v in present):
                columns[key] = pa.array(
                    [v if isinstance(v, str) else None for v in values], type=pa.string()
                )
            elif present and all(isinstance(v, int) and not isinstance(v, bool) for v in present):
                columns[key] = pa.array(values, type=pa.int64())
            else:
                columns[key] = pa.array(
                    [
                        math.nan if v is None or isinstance(v, (str, bool)) else float(v)
                        for v in values
                    ],
                    type=pa.float64(),
                )
        return pa.table(columns)

    def write(self) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        partial = self.path.with_name(self.path.name + ".partial")
        pq.write_table(self.table(), partial)
        os.replace(partial, self.path)
        self._written_at, self._unwritten = time.monotonic(), 0
