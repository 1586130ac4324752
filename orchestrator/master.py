"""The co-simulation master: a fixed-step loop over explicit components and connections.

Gauss-Seidel (default order trajectory -> controller -> plant): each component, in order, takes
its inputs from the latest outputs, then advances. Jacobi: every component takes its inputs from
the outputs of the previous step, then all advance. Connections are compiled once into index
arrays, so a step is copies between numpy arrays and one advance per component.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from .scenario import Scenario


@dataclass
class _Link:
    source: object
    src_index: np.ndarray
    dst_index: np.ndarray


class Master:
    def __init__(self, scenario: Scenario, components: dict, links: list[tuple[str, str, str, str]]):
        self.scenario = scenario
        self.components = components
        self.order = [components[n] for n in scenario.order]
        grouped: dict[tuple[str, str], list[tuple[int, int]]] = {}
        for sc, sp, dc, dp in links:
            src, dst = components[sc], components[dc]
            grouped.setdefault((sc, dc), []).append((src.outputs.index(sp), dst.inputs.index(dp)))
        self.incoming: dict[str, list[_Link]] = {n: [] for n in components}
        for (sc, dc), pairs in grouped.items():
            s, d = zip(*pairs)
            self.incoming[dc].append(_Link(components[sc], np.array(s), np.array(d)))
        self.steps = int(round(scenario.stop_time_s / scenario.step_s))

    def _pull(self, name: str, snapshot: dict | None = None) -> None:
        comp = self.components[name]
        for link in self.incoming[name]:
            values = snapshot[link.source.name] if snapshot is not None else link.source.out_values
            comp.in_values[link.dst_index] = values[link.src_index]

    def initialize(self, start_time_s: float = 0.0) -> None:
        for comp in self.order:
            comp.initialize(start_time_s)

    def step(self, t: float, h: float) -> None:
        if self.scenario.algorithm == "jacobi":
            snapshot = {c.name: c.out_values.copy() for c in self.order}
            for comp in self.order:
                self._pull(comp.name, snapshot)
            for comp in self.order:
                comp.advance(t, h)
        else:
            for comp in self.order:
                self._pull(comp.name)
                comp.advance(t, h)

    def run(self, on_step: Callable[[int, float], None] | None = None) -> int:
        """Run to stop time; ``on_step(k, t)`` after each step k (which began at t). Returns steps."""
        h = self.scenario.step_s
        for k in range(self.steps):
            t = k * h
            self.step(t, h)
            if on_step is not None:
                on_step(k, t)
        return self.steps

    def terminate(self) -> None:
        """Terminate every component, even if one fails; then raise the first failure."""
        failures = []
        for comp in self.order:
            try:
                comp.terminate()
            except Exception as exc:  # noqa: BLE001 - collected and re-raised below
                failures.append(exc)
        if failures:
            raise failures[0]
