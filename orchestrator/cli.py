"""The ``wdpr-cosim`` command: one entry point, one subcommand per job.

The subcommands' modules (numpy, numba, the FMU runtime: a second or more) are imported inside
:func:`main`, so that a Ctrl-C while they load is a one-line "interrupted", not a traceback.
"""

from __future__ import annotations

import argparse
import os
import sys


def build_parser() -> argparse.ArgumentParser:
    from . import build_command, feasibility_command, pmac_command, run_command, sweep_command

    parser = argparse.ArgumentParser(
        prog="wdpr-cosim", description="FMI co-simulation of a wire-driven parallel robot"
    )
    sub = parser.add_subparsers(dest="command", required=True)
    feasibility_command.add_parser(sub)
    build_command.add_parser(sub)
    run_command.add_parsers(sub)
    pmac_command.add_parser(sub)
    sweep_command.add_parsers(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    try:
        from wdpr.errors import WdprError

        parser = build_parser()
    except KeyboardInterrupt:
        print("wdpr-cosim: interrupted", file=sys.stderr)
        return 130
    args = parser.parse_args(argv)
    try:
        return int(args.handler(args) or 0)
    except WdprError as exc:
        print(f"wdpr-cosim {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # Ctrl-C outside a run's loop (imports, start-up, a sweep's set-up)
        print(f"wdpr-cosim {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader of our output went away (`| head`): nothing left to say
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141


if __name__ == "__main__":
    sys.exit(main())
