"""The co-simulation master: a fixed-step loop over explicit components and connections.

Gauss-Seidel (default order trajectory -> controller -> plant): each component, in order, takes
its inputs from the latest outputs, then advances. Jacobi: every component takes its inputs from
the outputs of the previous step, then all advance. Connections are compiled once into index
arrays or, where ports are consecutive on both sides, slices, so a step is copies between numpy
arrays and one advance per component. Components keep their in_values / out_values arrays for
their whole life, so a slice link is compiled once more, into a pair of views of those arrays:
copying a view into a view costs a third of slicing both each step. An FMU takes the view pairs
of its own inputs and makes the copies in its compiled step, just before its FMI calls.

When every component has a compiled step, ``run`` steps in C (orchestrator/cosim/master_loop.py:
the same copies and advances, in the same order, with the log's rows written there too), one
call per batch of steps; ``step`` is always the Python loop.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from component_api.component import Component
from orchestrator.cosim.master_loop import CompiledLoop, RowLog, compiled_loop
from orchestrator.cosim.scenario import Scenario


def _runs(pairs: list[tuple[int, int]]) -> list[tuple[slice, slice]]:
    """(source index, destination index) pairs as runs that are consecutive on both sides."""
    runs: list[tuple[tuple[int, int], tuple[int, int]]] = []
    pairs = sorted(pairs, key=lambda p: p[1])
    for src, dst in pairs:
        if runs and runs[-1][0][1] == src and runs[-1][1][1] == dst:
            runs[-1] = ((runs[-1][0][0], src + 1), (runs[-1][1][0], dst + 1))
        else:
            runs.append(((src, src + 1), (dst, dst + 1)))
    return [(slice(*s), slice(*d)) for s, d in runs]


def _copies(pairs: list[tuple[int, int]]) -> list[tuple[slice | np.ndarray, slice | np.ndarray]]:
    """How to copy one link: a slice per run when there are few runs (a slice copy costs a
    third of a fancy-indexed one), else one index array per side."""
    runs = _runs(pairs)
    if len(runs) <= 3:
        return [(d, s) for s, d in runs]
    src, dst = zip(*pairs, strict=True)
    return [(np.array(dst), np.array(src))]


class Master:
    def __init__(
        self,
        scenario: Scenario,
        components: dict[str, Component],
        links: list[tuple[str, str, str, str]],
    ) -> None:
        self.scenario = scenario
        self.components = components
        self.order = [components[n] for n in scenario.order]
        grouped: dict[tuple[str, str], list[tuple[int, int]]] = {}
        for sc, sp, dc, dp in links:
            src, dst = components[sc], components[dc]
            grouped.setdefault((sc, dc), []).append((src.outputs.index(sp), dst.inputs.index(dp)))
        # Jacobi reads the outputs of the previous step: a copy of every output array, kept here
        self._snapshot = {n: np.zeros(len(c.out_values)) for n, c in components.items()}
        # name -> [(src name, dst index, src index)]
        self._pulls: dict[str, list[tuple]] = {n: [] for n in components}
        for (sc, dc), pairs in grouped.items():
            self._pulls[dc].extend((sc, d, s) for d, s in _copies(pairs))
        sources = (
            self._snapshot
            if scenario.algorithm == "jacobi"
            else {n: o.out_values for n, o in components.items()}
        )
        self._plans = [self._plan(c, sources) for c in self.order]
        self._step = (
            self._step_jacobi if scenario.algorithm == "jacobi" else self._step_gauss_seidel
        )
        self.steps = int(round(scenario.stop_time_s / scenario.step_s))
        self.loop_kind = ""  # what ran: "compiled" or "python" (set by run)

    def _plan(
        self, comp: Component, sources: dict[str, np.ndarray]
    ) -> tuple[Callable, tuple, tuple]:
        """(advance, (input view, source view) pairs, (inputs, indices, source, indices) gathers).
        A component that takes its input copies (an FMU: ``take_input_copies``) makes the view
        pairs itself at the start of its advance, which is where the master would make them."""
        views, gathers = [], []
        for sc, d, s in self._pulls[comp.name]:
            if isinstance(d, slice):
                views.append((comp.in_values[d], sources[sc][s]))
            else:
                gathers.append((comp.in_values, d, sources[sc], s))
        if views and comp.take_input_copies(tuple(views)):
            views = []
        return comp.advance, tuple(views), tuple(gathers)

    def initialize(self, start_time_s: float = 0.0) -> None:
        for comp in self.order:
            comp.initialize(start_time_s)

    def step(self, t: float, h: float) -> None:
        self._step(t, h)

    def _step_gauss_seidel(self, t: float, h: float) -> None:
        for advance, views, gathers in self._plans:
            for dst, src in views:
                dst[...] = src
            for dst, d, src, s in gathers:
                dst[d] = src[s]
            advance(t, h)

    def _step_jacobi(self, t: float, h: float) -> None:
        for name, snap in self._snapshot.items():
            snap[...] = self.components[name].out_values
        for _, views, gathers in self._plans:
            for dst, src in views:
                dst[...] = src
            for dst, d, src, s in gathers:
                dst[d] = src[s]
        # (an FMU that took its input copies makes them here, from the snapshot)
        for advance, _, _ in self._plans:
            advance(t, h)

    def _compiled_loop(self) -> CompiledLoop | None:
        """The compiled loop, when every component has a compiled step (asked after initialize,
        when an FMU has its plan)."""
        return compiled_loop(
            self.order,
            [(views, gathers) for _, views, gathers in self._plans],
            [(snap, self.components[n].out_values) for n, snap in self._snapshot.items()],
            self.scenario.algorithm == "jacobi",
            self.scenario.step_s,
            self.components,
        )

    def run(
        self,
        log: RowLog | None = None,
        on_every: Callable[[int, float], None] | None = None,
        every: int = 1,
    ) -> int:
        """Run to stop time; log each step k (which began at t) into ``log``, and call
        ``on_every(k, t)`` after every ``every`` steps and the last. Returns the steps."""
        h, step = self.scenario.step_s, self._step
        loop = self._compiled_loop()
        self.loop_kind = "python" if loop is None else "compiled"
        # with nothing to call between batches, the compiled loop runs all steps in one call
        every = max(1, every if on_every is not None or loop is None else self.steps)
        for first in range(0, self.steps, every):
            last = min(first + every, self.steps) - 1
            if loop is not None:
                loop.run(first, last + 1, log)
            elif log is None:
                for k in range(first, last + 1):
                    step(k * h, h)
            else:
                record = log.record
                for k in range(first, last + 1):
                    t = k * h
                    step(t, h)
                    record(k, t)
            if on_every is not None:
                on_every(last, last * h)
        return self.steps

    def terminate(self) -> None:
        """Terminate every component, even if one fails; then raise the first failure."""
        failures = []
        for comp in self.order:
            try:
                comp.terminate()
            except Exception as exc:
                failures.append(exc)
        if failures:
            raise failures[0]
