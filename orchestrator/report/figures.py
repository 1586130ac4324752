"""Which of a run's figures are drawn, and on which of two processes.

A run is judged by the claims of one of the paper's sections (orchestrator.report.metrics,
``paper_section``), and its report draws that section's figures: Figures 6-13 for a run of
eq. (36) (section 5, orchestrator.report.figures_simulation), Figures 17-23 for a run of the
prototype's trajectory (section 6, orchestrator.report.figures_prototype). Each section's
figures are made for its own experiment: of the prototype's on a 6-DOF simulation run, Figure 17
shows what Figures 6-7 show, 19 what 8 shows, 23 one line of 9, and 20-22 a single motor of
eight. ``every`` (the commands' ``--all-figures``) draws both sections' figures, as a run of
another trajectory gets anyway.

Each set is drawn in two halves of about equal time (HALVES), one here and one in a forked
child (orchestrator.report.figure_processes). A half holds figures of the same layout where it
can: a figure drawn on the canvas of one before it costs less (orchestrator.report.figure_drawing).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from orchestrator.log.reader import RunData
from orchestrator.report import figures_prototype as proto
from orchestrator.report import figures_simulation as sim
from orchestrator.report.figure_drawing import drawing
from orchestrator.report.metrics import paper_section

Draw = Callable[[RunData, Path], list[Path]]

# each section's figures in two halves of about equal time, each with the figures of the same
# layout together: Figures 6, 7 (three axes each) and 10 (six), against the section's five of
# one axes (drawn on one canvas). A 10 s run, 2026-12-24: 0.42 and 0.38 s, against 0.42 and
# 0.50 s for the halves before (6, 7, 8, 13 | 10, 9, 11, 12) with a new figure each
HALVES: dict[str, tuple[tuple[Draw, ...], tuple[Draw, ...]]] = {
    "simulation": (
        (sim.fig06, sim.fig07, sim.fig10),
        (sim.fig08, sim.fig09, sim.fig11, sim.fig12, sim.fig13),
    ),
    "prototype": (
        (proto.fig17, proto.fig18, proto.fig19),
        (proto.fig20, proto.fig21, proto.fig22, proto.fig23),
    ),
}


def drawn_sections(run: RunData, every: bool = False) -> list[str]:
    """The sections whose figures the report of ``run`` draws (see the module docstring)."""
    section = None if every else paper_section(run)
    return [section] if section is not None else list(HALVES)


def _half(run: RunData, folder: Path, every: bool, which: int) -> list[Path]:
    """Half ``which`` of each section drawn, the halves taken the other way round in every
    second section: with both sections, one process draws Figures 6, 7, 10 and 20-23, the
    other the eleven of one axes (0.64 and 0.59 s, against 0.71 and 0.57 s for 6, 7, 10,
    17-19 | 8, 9, 11-13, 20-23; 2026-12-24)."""
    written: list[Path] = []
    with drawing():
        for i, section in enumerate(drawn_sections(run, every)):
            for draw in HALVES[section][which ^ (i % 2)]:
                written += draw(run, folder)
    return written


def first_half(run: RunData, folder: Path, every: bool = False) -> list[Path]:
    return _half(run, folder, every, 0)


def second_half(run: RunData, folder: Path, every: bool = False) -> list[Path]:
    return _half(run, folder, every, 1)


def write_figures(run: RunData, folder: Path, every: bool = False) -> list[Path]:
    """The report's figures (see the module docstring), sorted by name (the paper's order), on
    two processes where forking is safe: the first half here, the second in a forked child at
    the same time (orchestrator.report.figure_processes). (All 15 in one process: 3.1-3.2 s
    against 1.9-2.1 on two, 2026-12-18.) All here where forking is not safe (other threads
    running, or no fork on this system), and the child's half here if the child failed."""
    from orchestrator.report.figure_processes import draw_in_child

    folder.mkdir(parents=True, exist_ok=True)
    child = draw_in_child("second_half", run, folder, every)
    try:
        written = first_half(run, folder, every)
    finally:  # the child is waited for, whatever happened here
        drawn = child.written() if child is not None else None
    return sorted(written + (drawn if drawn is not None else second_half(run, folder, every)))
