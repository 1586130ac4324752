"""The compiled-kernel cache is keyed by the kernel sources, so a cached caller never keeps
running an edited callee from another file (numba alone checks a function's own file only)."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

from numba import config

from wdpr import jit

REPO = Path(__file__).resolve().parents[2]


def test_the_digest_follows_the_contents_of_the_sources(tmp_path):
    a, b = tmp_path / "a.py", tmp_path / "b.py"
    a.write_text("x = 1\n")
    b.write_text("y = 2\n")
    first = jit.sources_digest([a, b])
    assert jit.sources_digest([a, b]) == first
    b.write_text("y = 3\n")
    assert jit.sources_digest([a, b]) != first


def test_the_numba_cache_folder_is_the_one_named_by_the_kernel_sources():
    assert config.CACHE_DIR == str(jit.kernel_cache_dir())
    assert Path(config.CACHE_DIR).name.endswith(jit.sources_digest(jit._KEY_SOURCES))
    assert all(p in jit._KEY_SOURCES for p in (REPO / "wdpr").glob("*.py"))


def _run(folder: Path, cache: Path) -> str:
    env = {**os.environ, "XDG_CACHE_HOME": str(cache), "PYTHONPATH": f"{folder}{os.pathsep}{REPO}"}
    env.pop("NUMBA_CACHE_DIR", None)
    env.pop("NUMBA_DISABLE_JIT", None)
    out = subprocess.run([sys.executable, "-c", "import caller; print(caller.f())"], cwd=folder, env=env,
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    return out.stdout.strip()


def test_a_cached_caller_sees_an_edited_callee_in_another_file(tmp_path):
    folder, cache = tmp_path / "src", tmp_path / "cache"
    folder.mkdir()
    (folder / "callee.py").write_text(textwrap.dedent("""
        from wdpr.jit import kernel, key_kernel_cache_on
        key_kernel_cache_on(__file__)

        @kernel
        def g():
            return 1
    """))
    (folder / "caller.py").write_text(textwrap.dedent("""
        from wdpr.jit import kernel
        import callee

        @kernel
        def f():
            return callee.g() + 10
    """))
    assert _run(folder, cache) == "11"
    assert any(cache.rglob("*.nbi")), "nothing was cached"
    (folder / "callee.py").write_text((folder / "callee.py").read_text().replace("return 1", "return 2"))
    assert _run(folder, cache) == "12"  # with numba's own check alone, f's cache would still say 11
