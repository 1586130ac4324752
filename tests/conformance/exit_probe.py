"""One process of the exit test: load every FMU given, run 100 steps, free them, exit.

python -m tests.conformance.exit_probe A.fmu [B.fmu ...]
"""

from __future__ import annotations

import sys
from pathlib import Path

from tests.conformance.conftest import CASES, run
from tests.conformance.harness import Loaded


def main(paths: list[str]) -> None:
    loaded = [Loaded(Path(p), f"probe{i}").instantiate().init() for i, p in enumerate(paths)]
    for inst in loaded:
        run(inst, CASES[inst.md.coSimulation.modelIdentifier], 100)
    for inst in loaded:
        inst.close()
    print("ok", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
