"""matplotlib loaded without the `set` docstrings it writes (orchestrator.report.matplotlib_loading):
only where it is loaded that way first; a process that had matplotlib already keeps it whole."""

from __future__ import annotations

import subprocess
import sys

PROBE = """
import sys
if sys.argv[1] == "after":
    import matplotlib.figure
from orchestrator.report.matplotlib_loading import load_matplotlib_without_set_docs
load_matplotlib_without_set_docs()
import matplotlib.artist
from matplotlib.lines import Line2D
from matplotlib.text import Text
line = Line2D([0.0, 1.0], [0.0, 1.0])
line.set(linewidth=2.5, color="r", ls="--")  # the keywords and aliases set() takes
print(Line2D.set.__doc__ is None, matplotlib.artist.kwdoc(Text) == "", line.get_linewidth(),
      line.get_color(), line.get_linestyle())
"""


def _probe(order: str) -> str:
    done = subprocess.run([sys.executable, "-c", PROBE, order], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return done.stdout.strip()


def test_loaded_first_it_drops_the_set_docstrings_and_set_still_takes_every_keyword():
    assert _probe("first") == "True True 2.5 r --"


def test_a_process_with_matplotlib_already_loaded_keeps_its_docstrings():
    assert _probe("after") == "False False 2.5 r --"
