"""The ``wdpr-cosim`` command: one entry point, one subcommand per job.

The subcommands' modules are imported inside :func:`main`, so that a Ctrl-C while they load is a
one-line "interrupted", not a traceback. Building the parser imports numpy and the commands'
argument tables only; what a command needs besides (numba's kernels, scipy, FMPy and the FMU
runtime: a second or more) it imports when it runs, so ``--help`` or a mistyped option does not
wait for them (tests/test_cli.py).

Whatever goes wrong is one line on stderr: bad input (a scenario, an option, a file, a port)
exits 2 naming the thing, its value and what is allowed; an error of the machine (a disk that is
full, a folder that cannot be written) exits 2 with the system's words; anything else is a bug,
said as "internal error" with exit 70. ``--debug`` (before the subcommand) shows the traceback
of the last two instead.

The console script (:func:`entry`) ends a command whose outputs are all closed when it returns
(QUICK_EXIT) without the interpreter's teardown; :func:`main` itself returns, for the tests.
"""

from __future__ import annotations

import argparse
import atexit
import contextlib
import os
import sys
import threading


def build_parser() -> argparse.ArgumentParser:
    from orchestrator.commands import build as build_command
    from orchestrator.commands import feasibility as feasibility_command
    from orchestrator.commands import pmac_sim as pmac_command
    from orchestrator.commands import run as run_command
    from orchestrator.commands import sweep as sweep_command

    parser = argparse.ArgumentParser(
        prog="wdpr-cosim", description="FMI co-simulation of a wire-driven parallel robot"
    )
    parser.add_argument(
        "--debug",
        action="store_true",
        help="show the traceback of an unexpected error instead of its one-line summary",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    feasibility_command.add_parser(sub)
    build_command.add_parser(sub)
    run_command.add_parsers(sub)
    pmac_command.add_parser(sub)
    sweep_command.add_parsers(sub)
    return parser


def _stop_listening_for_ctrl_c() -> None:
    """Once interrupted, the way out is not interrupted again: a second Ctrl-C (or one still
    pending from inside compiled code) would otherwise raise in the exit path, and Python then
    ends by SIGINT instead of with status 130."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _command(argv: list[str] | None) -> str | None:
    """The subcommand named in ``argv`` (sys.argv's if None): its first word that is no option."""
    words = [a for a in (sys.argv[1:] if argv is None else argv) if not a.startswith("-")]
    return words[0] if words else None


def main(argv: list[str] | None = None) -> int:
    command = _command(argv)
    if command == "run":
        # its log writer starts now, beside this process's imports
        from orchestrator.log.writer_spawn import discard_spare, start_spare
    elif command == "report" and "--no-figures" not in (sys.argv[1:] if argv is None else argv):
        # its figure worker starts now: it loads matplotlib beside this process's imports
        from orchestrator.report.figure_processes import discard_spare, start_spare
    else:
        return _main(argv)
    start_spare()
    try:
        return _main(argv)
    finally:
        discard_spare()


def _main(argv: list[str] | None) -> int:
    try:
        from wdpr.errors import WdprError

        parser = build_parser()
    except KeyboardInterrupt:
        _stop_listening_for_ctrl_c()
        print("wdpr-cosim: interrupted", file=sys.stderr)
        return 130
    args = parser.parse_args(argv)
    try:
        return int(args.handler(args) or 0)
    except WdprError as exc:
        print(f"wdpr-cosim {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # Ctrl-C outside a run's loop (imports, start-up, a sweep's set-up)
        _stop_listening_for_ctrl_c()
        print(f"wdpr-cosim {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader of our output went away (`| head`): nothing left to say
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141
    except OSError as exc:  # the machine's: a full disk, a folder we may not write
        if args.debug:
            raise
        print(f"wdpr-cosim {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except Exception as exc:  # a bug: one line, and how to see more
        if args.debug:
            raise
        detail = " ".join(str(exc).split())[:300]
        print(
            f"wdpr-cosim {args.command}: internal error {type(exc).__name__}: {detail} "
            "(a bug; --debug shows where)",
            file=sys.stderr,
        )
        return 70


# The commands that have closed every file, child process and thread of theirs when main
# returns (the log writer and the figure processes are waited for), so nothing is left to
# finish: their process ends without the interpreter's teardown, which unloads numba's LLVM,
# the FMUs' libraries and matplotlib and frees a heap of a few hundred MB (measured 2026-12-23:
# 0.37-0.54 s after a run, 0.16-0.19 s after a report, for nothing).
QUICK_EXIT = frozenset({"run", "report", "export", "recover", "export-ssp"})


def entry(argv: list[str] | None = None) -> None:
    """The ``wdpr-cosim`` console script: :func:`main`, then the exit with its status; after a
    QUICK_EXIT command with no other thread left, once the exit handlers have run and the
    output is flushed, without the interpreter's teardown."""
    code = main(argv)
    others_running = any(
        t is not threading.main_thread() and t.is_alive() and not t.daemon
        for t in threading.enumerate()
    )
    if _command(argv) in QUICK_EXIT and not others_running:
        atexit._run_exitfuncs()  # logging's flush, weakref finalizers (temporary folders)
        for stream in (sys.stdout, sys.stderr):
            with contextlib.suppress(OSError, ValueError):  # a reader gone (exit 141)
                stream.flush()
        os._exit(code)
    sys.exit(code)


if __name__ == "__main__":
    entry()
