"""matplotlib loaded for drawing figures only, without the text it writes for help().

For the processes of our commands that draw a report's figures (the figure processes of
orchestrator.report.figure_processes, and `wdpr-cosim run`'s import of the report beside its
compiled loop), never for a process that imports our modules as a library: there a user's
matplotlib is left as it comes.
"""

from __future__ import annotations

import sys


def _no_kwdoc(artist: object) -> str:
    return ""


def _no_set_signature(cls: type) -> None:
    return None


def load_matplotlib_without_set_docs() -> None:
    """Load matplotlib's artist module with two of its functions replaced, before the rest of
    matplotlib is imported: ``kwdoc`` (the text of an artist class's properties, for
    docstrings) and ``Artist._update_set_signature_and_docstring`` (the signature and docstring
    of each artist class's ``set``, made at the class's definition by inspecting every
    ``set_*`` method). They make half of matplotlib's import: 0.24-0.26 s without them against
    0.39-0.53 s on this machine (2026-12-24), and only ``help()`` and IDEs read what they make.
    What the figures call is unchanged: ``set`` of every artist still calls ``Artist.set`` with
    the same keywords (inherited where the class made none), and the PNGs are byte-identical
    (tests/orchestrator/test_figure_processes.py compares all 15). Nothing is replaced once
    matplotlib's artists are defined, nor where these names are not matplotlib's (another
    release): there the import is just slower."""
    if "matplotlib.figure" in sys.modules:  # its artists are defined: too late to save anything
        return
    import matplotlib.artist as artist

    update = "_update_set_signature_and_docstring"
    if not callable(getattr(artist, "kwdoc", None)) or not hasattr(artist.Artist, update):
        return
    artist.kwdoc = _no_kwdoc
    setattr(artist.Artist, update, classmethod(_no_set_signature))
