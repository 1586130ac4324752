"""Unpack an FMU once into a folder named by its content, and reuse it.

FMPy extracts to a new temporary folder each time, and the numba cache of the FMU's kernels is
named by their source files' paths, so every process would compile again (10-20 s). Extracting to
``$XDG_CACHE_HOME/wdpr-cosim/fmus/<name>-<content digest>/`` keeps it: the first process
compiles, the rest load the cache. An FMU with other content gets another folder; a rebuild of
the same sources (same GUID, same entry CRCs) reuses the folder.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import tempfile
import zipfile
from pathlib import Path


def user_cache_dir(name: str) -> Path:
    """``$XDG_CACHE_HOME/wdpr-cosim/<name>`` (``~/.cache`` by default). Raises KeyError or
    RuntimeError when this process has no home folder. (wdpr.jit, which cannot import this
    package, finds its numba folder the same way.)"""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "wdpr-cosim" / name


def cache_root() -> Path:
    return user_cache_dir("fmus")


def content_digest(fmu: Path) -> str:
    """Digest of every entry's name and CRC: the same for two builds of the same content."""
    digest = hashlib.sha256()
    with zipfile.ZipFile(fmu) as archive:
        for info in sorted(archive.infolist(), key=lambda i: i.filename):
            if info.filename != "modelDescription.xml":  # its generation date changes per build
                digest.update(f"{info.filename}:{info.CRC}:{info.file_size};".encode())
        digest.update(archive.read("modelDescription.xml").split(b'guid="')[1].split(b'"')[0])
    return digest.hexdigest()[:16]


def extract_cached(fmu: str | Path, root: Path | None = None) -> Path:
    fmu = Path(fmu)
    digest = content_digest(fmu)
    target = (root or cache_root()) / f"{fmu.stem}-{digest}"
    if (target / "modelDescription.xml").exists():
        return target
    target.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{fmu.stem}-", dir=target.parent))
    with zipfile.ZipFile(fmu) as archive:
        archive.extractall(staging)
    try:
        staging.rename(target)  # atomic: concurrent processes never see half a folder
    except OSError:
        shutil.rmtree(staging, ignore_errors=True)  # another process won the race
    return target
