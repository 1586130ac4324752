"""The layout of a logged row, shared by the log writer, the in-memory log and the live view:
``[k, t, initial]`` then every component's outputs (those with any), in the components' order."""

from __future__ import annotations

from component_api.component import Component

HEAD = 3  # k, t, initial


def row_layout(
    components: dict[str, Component],
) -> tuple[list[Component], list[tuple[int, int]], int]:
    """(the components that have outputs, each one's (start, end) columns in a row, the row's
    width)."""
    order = [c for c in components.values() if len(c.outputs)]
    spans, offset = [], HEAD
    for comp in order:
        spans.append((offset, offset + len(comp.outputs)))
        offset += len(comp.outputs)
    return order, spans, offset
