"""Command-line argument checks of the orchestrator's commands (the configuration and run errors
are component_api.errors)."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator


def tcp_port(text: str) -> int:
    """A command-line TCP port (argparse ``type``): an integer in 0..65535, 0 for any free port."""
    import argparse

    try:
        value = int(text)
    except ValueError:
        value = -1
    if not 0 <= value <= 65535:
        raise argparse.ArgumentTypeError(
            f"{text!r}: a TCP port is an integer in 0..65535 (0: any free port)"
        )
    return value


class LazyChoices:
    """argparse ``choices`` made when first needed (a value to check, a help to print), so that
    building the parser does not import the module that has them: the trajectories' table sits
    beside their numba kernels, a second of imports that every other command would wait for."""

    def __init__(self, load: Callable[[], Iterable[str]]) -> None:
        self._load = load
        self._names: list[str] | None = None

    def _all(self) -> list[str]:
        if self._names is None:
            self._names = sorted(self._load())
        return self._names

    def __contains__(self, item: object) -> bool:
        return item in self._all()

    def __iter__(self) -> Iterator[str]:
        return iter(self._all())
