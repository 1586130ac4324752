"""Where an FMU's Python finds numpy, scipy and numba: the environment it runs its code with.

The FMU's binary starts (or joins) the CPython it was built with, found through the base
installation recorded in ``resources/python_home.txt``; the packages the physics needs live in
some environment of that CPython. At fmi2Instantiate the first of these that has all of them,
for the same minor version, is used, and the FMU logs which:

1. ``WDPR_FMU_PYTHON``: an interpreter (``/path/bin/python3``) or an environment folder;
2. the interpreter the FMU runs in, when it can import them already (a Python host such as FMPy
   in an environment that has them);
3. the active virtual environment (``VIRTUAL_ENV``);
4. the environment that built the FMU (``resources/python_paths.txt``), if it still exists;
5. ``python3`` on PATH.

A candidate's site directories are asked of its own interpreter (a subprocess of some 20 ms),
and only the one chosen is added to ``sys.path``, ahead of the base installation's own site
directory (whose older numpy, say, would otherwise be found first). When none has every package, fmi2Instantiate
fails with one message naming what each candidate lacked and how to point the FMU elsewhere.
"""

from __future__ import annotations

import importlib.machinery
import importlib.util
import os
import shutil
import subprocess
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from fmu_runtime.errors import FmiCallError

REQUIRED = ("numpy", "scipy", "numba")
PYTHON_ENV = "WDPR_FMU_PYTHON"
_ASK = (
    "import site, sys; print(sys.version_info[0], sys.version_info[1]); "
    "print(*site.getsitepackages(), sep='\\n')"
)


@dataclass(frozen=True)
class Candidate:
    source: str  # where it came from, as the messages say it
    site_dirs: tuple[str, ...]
    problem: str = ""  # why it cannot be used ('' if it can)


def _missing(site_dirs: tuple[str, ...]) -> list[str]:
    return [
        name
        for name in REQUIRED
        if importlib.machinery.PathFinder.find_spec(name, list(site_dirs)) is None
    ]


def _interpreter_of(path: str) -> str | None:
    """The interpreter ``path`` names: itself, or an environment folder's bin/python3."""
    p = Path(path)
    if p.is_dir():
        for name in ("bin/python3", "bin/python"):
            if (p / name).exists():
                return str(p / name)
        return None
    return str(p) if p.exists() else None


def _ask(source: str, interpreter: str | None) -> Candidate:
    """A candidate from an interpreter: its site directories, if its version is ours."""
    if interpreter is None:
        return Candidate(source, (), "no interpreter there")
    try:
        out = subprocess.run(
            [interpreter, "-I", "-c", _ASK], capture_output=True, text=True, timeout=20
        )
    except (OSError, subprocess.SubprocessError) as exc:
        return Candidate(source, (), f"{interpreter} does not run ({exc})")
    lines = out.stdout.split("\n")
    try:
        major, minor = (int(v) for v in lines[0].split())
    except ValueError:
        return Candidate(source, (), f"{interpreter} does not run (exit {out.returncode})")
    if (major, minor) != sys.version_info[:2]:
        ours = f"{sys.version_info[0]}.{sys.version_info[1]}"
        return Candidate(source, (), f"{interpreter} is Python {major}.{minor}, not {ours}")
    dirs = tuple(d for d in lines[1:] if d.strip())
    return _checked(Candidate(f"{source} ({interpreter})", dirs))


def _checked(candidate: Candidate) -> Candidate:
    missing = _missing(candidate.site_dirs)
    if missing:
        return Candidate(candidate.source, candidate.site_dirs, f"lacks {', '.join(missing)}")
    return candidate


def _candidates(recorded: list[str]) -> Iterator[Candidate]:
    """The places to look, in order (see the module docstring). A generator: each is asked only
    when the ones before it did not do."""
    given = os.environ.get(PYTHON_ENV, "")
    if given:
        yield _ask(f"{PYTHON_ENV}={given}", _interpreter_of(given))
    here = [n for n in REQUIRED if importlib.util.find_spec(n) is None]
    yield Candidate(
        "the interpreter this FMU runs in", (), f"lacks {', '.join(here)}" if here else ""
    )
    venv = os.environ.get("VIRTUAL_ENV", "")
    if venv:
        yield _ask(f"VIRTUAL_ENV={venv}", _interpreter_of(venv))
    if recorded:
        existing = tuple(d for d in recorded if Path(d).is_dir())
        source = "the environment that built this FMU"
        yield (
            _checked(Candidate(source, existing))
            if existing
            else Candidate(source, (), f"{', '.join(recorded)} no longer exist(s)")
        )
    yield _ask("python3 on PATH", shutil.which("python3"))


_chosen: str | None = None  # what the first instantiation in this process used


def use_environment(recorded: list[str]) -> str:
    """Add the first usable candidate's site directories to ``sys.path``; return what was used,
    for the log. Raises FmiCallError naming every candidate's problem when none is usable.
    Chosen once a process: the packages, once imported, are the process's whichever FMU asks."""
    import site

    global _chosen
    if _chosen is not None:
        return _chosen
    tried: list[Candidate] = []
    for candidate in _candidates(recorded):
        tried.append(candidate)
        if not candidate.problem:
            break
    else:
        ours = f"{sys.version_info[0]}.{sys.version_info[1]}"
        said = "; ".join(f"{c.source}: {c.problem}" for c in tried)
        raise FmiCallError(
            f"fmi2Instantiate: no Python environment with {', '.join(REQUIRED)} for this FMU's "
            f"CPython {ours} ({said}); set {PYTHON_ENV} to an interpreter or environment of "
            f"CPython {ours} that has them (pip install numpy scipy numba)"
        )
    before = list(sys.path)
    for d in candidate.site_dirs:
        if d not in sys.path:
            site.addsitedir(d)
    added = [p for p in sys.path if p not in before]
    if added:  # ahead of the first site directory that was there
        first = next((i for i, p in enumerate(before) if "-packages" in p), len(before))
        sys.path[:] = before[:first] + added + before[first:]
    _chosen = candidate.source
    return _chosen
