"""Command-line argument checks of the orchestrator's commands (the configuration and run errors
are component_api.errors)."""

from __future__ import annotations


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
