from pathlib import Path

import pytest

from fmu_runtime.build_all import build_all

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"


@pytest.fixture(scope="session")
def built_fmus(tmp_path_factory):
    """Fresh FMUs for this session, so the runs never use a stale dist/."""
    return {p.stem: p for p in build_all(tmp_path_factory.mktemp("dist"))}


def short_scenario(
    tmp_path: Path, base: str, fmus: dict, stop_time_s: float = 0.2, **replace
) -> Path:
    """A copy of a packaged scenario that runs for ``stop_time_s`` on this session's FMUs."""
    text = (SCENARIOS / f"{base}.toml").read_text()
    text = text.replace("stop_time_s = 10.0", f"stop_time_s = {stop_time_s}").replace(
        "stop_time_s = 5.0", f"stop_time_s = {stop_time_s}"
    )
    for name, path in fmus.items():
        text = text.replace(f'fmu = "{name}"', f'fmu = "{path}"')
    for old, new in replace.items():
        text = text.replace(old, new)
    path = tmp_path / f"{base}-short.toml"
    path.write_text(text)
    return path
