"""Build every FMU of the project into a folder (default dist/): ``python -m fmu_runtime.build_all``."""

from __future__ import annotations

import argparse
from pathlib import Path

from fmu_runtime.build import REPO, build_fmu
from fmu_runtime.variables import Var


def catalog() -> list[tuple[Path, list[Var], Path]]:
    """(slave script, variable table, documentation folder) of each FMU."""
    from controller_fmu.variables import VARIABLES as CONTROLLER
    from disturbance_fmu.variables import VARIABLES as DISTURBANCE
    from plant_fmu.variables import VARIABLES as PLANT
    from trajectory_fmu.variables import VARIABLES as TRAJECTORY

    return [
        (REPO / "plant_fmu" / "WDPRPlant.py", PLANT, REPO / "plant_fmu" / "documentation"),
        (
            REPO / "controller_fmu" / "RBFAdaptivePD.py",
            CONTROLLER,
            REPO / "controller_fmu" / "documentation",
        ),
        (
            REPO / "trajectory_fmu" / "WDPRTrajectory.py",
            TRAJECTORY,
            REPO / "trajectory_fmu" / "documentation",
        ),
        (
            REPO / "disturbance_fmu" / "WDPRDisturbance.py",
            DISTURBANCE,
            REPO / "disturbance_fmu" / "documentation",
        ),
    ]


def build_all(dest: Path) -> list[Path]:
    return [
        build_fmu(script, table, dest, docs if docs.exists() else None)
        for script, table, docs in catalog()
    ]


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--dest", type=Path, default=REPO / "dist")
    args = parser.parse_args(argv)
    for path in build_all(args.dest):
        print(f"built {path}")


if __name__ == "__main__":
    main()
