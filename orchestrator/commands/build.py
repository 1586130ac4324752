"""``wdpr-cosim build``: the same as build_fmus.sh."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("build", help="build the FMUs (dist/WDPRPlant.fmu, ...)")
    p.add_argument("--dest", type=Path, default=Path("dist"), help="output folder (default dist/)")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from fmu_runtime.build_all import build_all

    for path in build_all(args.dest):
        print(f"built {path}")
    return 0
