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
    assert str(jit.kernel_cache_dir()) == config.CACHE_DIR
    assert Path(config.CACHE_DIR).name.endswith(jit.sources_digest(jit._KEY_SOURCES))
    assert all(p in jit._KEY_SOURCES for p in (REPO / "wdpr").glob("*.py"))


def _run(folder: Path, cache: Path) -> str:
    env = {**os.environ, "XDG_CACHE_HOME": str(cache), "PYTHONPATH": f"{folder}{os.pathsep}{REPO}"}
    env.pop("NUMBA_CACHE_DIR", None)
    env.pop("NUMBA_DISABLE_JIT", None)
    out = subprocess.run(
        [sys.executable, "-c", "import caller; print(caller.f())"],
        cwd=folder,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    return out.stdout.strip()


def test_a_cached_caller_sees_an_edited_callee_in_another_file(tmp_path):
    folder, cache = tmp_path / "src", tmp_path / "cache"
    folder.mkdir()
    (folder / "callee.py").write_text(
        textwrap.dedent("""
        from wdpr.jit import kernel, key_kernel_cache_on
        key_kernel_cache_on(__file__)

        @kernel
        def g():
            return 1
    """)
    )
    (folder / "caller.py").write_text(
        textwrap.dedent("""
        from wdpr.jit import kernel
        import callee

        @kernel
        def f():
            return callee.g() + 10
    """)
    )
    assert _run(folder, cache) == "11"
    assert any(cache.rglob("*.nbi")), "nothing was cached"
    (folder / "callee.py").write_text(
        (folder / "callee.py").read_text().replace("return 1", "return 2")
    )
    assert _run(folder, cache) == "12"  # with numba's own check alone, f's cache would still say 11


KERNEL_MODULE = textwrap.dedent("""
    from wdpr.jit import kernel

    @kernel
    def f():
        return 41 + 1
""")
REPORT = (
    "import mod; mod.f(); "
    "print(mod.f(), sum(mod.f.stats.cache_hits.values()), sum(mod.f.stats.cache_misses.values()))"
)


def _run_module(folder: Path, cache: Path) -> tuple[str, int, int]:
    env = {**os.environ, "XDG_CACHE_HOME": str(cache), "PYTHONPATH": f"{folder}{os.pathsep}{REPO}"}
    env.pop("NUMBA_CACHE_DIR", None)
    env.pop("NUMBA_DISABLE_JIT", None)
    out = subprocess.run(
        [sys.executable, "-c", REPORT],
        cwd=folder,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    value, hits, misses = out.stdout.split()
    return value, int(hits), int(misses)


def test_the_same_sources_in_a_fresh_folder_reuse_the_compiled_code_and_other_sources_do_not(
    tmp_path,
):
    """As an FMU unpacked by an importer into a new temporary folder each time: the copy of the
    same file, somewhere else and written later, loads the compiled code instead of compiling."""
    cache = tmp_path / "cache"
    first, second, edited = (tmp_path / name for name in ("unpack-1", "unpack-2", "unpack-3"))
    for folder, text in (
        (first, KERNEL_MODULE),
        (second, KERNEL_MODULE),
        (edited, KERNEL_MODULE.replace("41", "40")),
    ):
        folder.mkdir()
        (folder / "mod.py").write_text(text)
    assert _run_module(first, cache) == ("42", 0, 1)  # compiled
    # another modification time: numba's own stamp would differ
    os.utime(second / "mod.py", (1e9, 1e9))
    assert _run_module(second, cache) == ("42", 1, 0)  # loaded, from another folder
    # other content: compiled, never the cached 42
    assert _run_module(edited, cache) == ("41", 0, 1)
