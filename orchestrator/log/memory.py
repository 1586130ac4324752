"""A run's log kept in memory, as the arrays the log reader would give back: for runs whose
per-step record nobody will read (the runs of a sweep), so that they cost no writer process and
no MCAP file, and still get the same metrics and claim verdicts from the same code.

``MemoryLog`` has LogProcess's interface (record, the row buffer, metadata, wait_ready,
keep_off, the context manager); ``run_data()`` builds the RunData that ``read_run`` returns for the MCAP file the same
run would have written: the topics and fields of orchestrator.log.recorder.GROUPS, each message at
the time the recorder stamps it (a step's start for samples, its end for the plant's values, and
the plant's state before the first step), the metadata as strings, the scenario attached.
Tested field by field against a logged run (tests/orchestrator/test_memory_log.py).
"""

from __future__ import annotations

import numpy as np

from orchestrator.log.reader import RunData
from orchestrator.log.recorder import GROUPS, _indices
from orchestrator.log.rows import row_layout


class MemoryLog:
    def __init__(
        self,
        metadata: dict,
        attachments: dict,
        components: dict,
        step_s: float,
        log_every: int,
        steps: int,
    ) -> None:
        self._order, self._spans, offset = row_layout(components)
        self._components = components
        self._rows = np.full((steps // log_every + 2, offset), np.nan)
        self._n = 0
        self._step_s, self.log_every = step_s, log_every
        self._metadata = {
            name: {str(k): str(v) for k, v in values.items()} for name, values in metadata.items()
        }
        self._attachments = {name: data for name, (_, data) in attachments.items()}

    def __enter__(self) -> MemoryLog:
        return self

    def __exit__(self, *exc: BaseException | None) -> None:
        pass

    def wait_ready(self) -> None:
        pass

    def keep_off(self, cpus: set[int]) -> None:
        pass

    def record(self, k: int, t: float, initial: bool = False) -> None:
        if k % self.log_every and not initial:
            return
        if self._n == len(self._rows):  # more steps than planned (a master that rounds up)
            self._grow()
        row = self._rows[self._n]
        row[0], row[1], row[2] = k, t, initial
        for comp, (a, b) in zip(self._order, self._spans, strict=True):
            row[a:b] = comp.out_values
        self._n += 1

    def row_buffer(self) -> tuple[np.ndarray, int]:
        """The rows and how many are used, for the master's compiled loop to write into."""
        if self._n == len(self._rows):
            self._grow()
        return self._rows, self._n

    def rows_filled(self, used: int) -> None:
        self._n = used

    def _grow(self) -> None:
        self._rows = np.vstack([self._rows, np.full_like(self._rows, np.nan)])

    def metadata(self, name: str, values: dict[str, str]) -> None:
        self._metadata[name] = {str(k): str(v) for k, v in values.items()}

    def run_data(self) -> RunData:
        rows = self._rows[: self._n]
        t, initial = rows[:, 1], rows[:, 2] != 0
        end = np.where(initial, t, t + self._step_s)
        columns = {c.name: a for c, (a, _) in zip(self._order, self._spans, strict=True)}
        topics: dict[str, dict[str, np.ndarray]] = {}
        for group in GROUPS:
            comp = self._components.get(group.component)
            if comp is None or group.component not in columns:
                continue
            take = np.ones(len(rows), dtype=bool) if group.at_end else ~initial
            if not take.any():  # no message of this topic: the reader would not know the topic
                continue
            fields: dict[str, np.ndarray] = {"t": (end if group.at_end else t)[take]}
            for name in group.fields:
                idx, scalar = _indices(comp.outputs, name)
                if len(idx):
                    values = rows[take][:, columns[group.component] + idx]
                    fields[name] = values[:, 0] if scalar else values
            if len(fields) > 1:
                order = np.argsort(fields["t"], kind="stable")
                topics[group.topic] = {k: v[order] for k, v in fields.items()}
        return RunData(topics, dict(self._metadata), dict(self._attachments), True)
