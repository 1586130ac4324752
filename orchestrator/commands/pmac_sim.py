"""``wdpr-cosim pmac-sim``: the simulated Turbo PMAC on TCP (see hw_adapter/server.py).

asyncio and logging are imported by the command when it runs, not with its arguments: every
``wdpr-cosim`` command builds the whole parser, and asyncio's import (with ssl) is 30 ms of a
report's start (2026-12-24)."""

from __future__ import annotations

import argparse
import sys

from orchestrator.commands.arguments import tcp_port


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "pmac-sim", help="run the simulated Turbo PMAC (servo core + Ethernet protocol) on TCP"
    )
    p.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1)")
    p.add_argument(
        "--port",
        type=tcp_port,
        default=1025,
        help="PMAC Ethernet port (default 1025; 0: any free port)",
    )
    mode = p.add_mutually_exclusive_group()
    mode.add_argument(
        "--realtime", action="store_true", help="advance the servo loop on the wall clock (default)"
    )
    mode.add_argument(
        "--lockstep", action="store_true", help="advance only when asked on the side channel"
    )
    p.add_argument(
        "--lockstep-port",
        type=tcp_port,
        default=1026,
        help="side channel port: ADVANCE in lock-step mode, FAULT in both (default 1026)",
    )
    p.add_argument(
        "--servo-clock",
        choices=("spin", "sleep"),
        default="spin",
        help="real-time mode: between servo cycles, spin (poll without blocking; cycles on time, one "
        "core busy; default) or sleep (until each cycle is due; every request then waits for a wake-up)",
    )
    p.add_argument(
        "--rt-priority",
        type=int,
        metavar="N",
        help="real-time mode: run the servo loop at SCHED_FIFO priority N (1-99; needs root or "
        "CAP_SYS_NICE, and with the spinning clock kernel.sched_rt_runtime_us=-1; see "
        "hw_adapter/realtime_priority.py)",
    )
    p.add_argument("--geometry", default="feasible", help="geometry variant of the simulated robot")
    p.add_argument(
        "--cid",
        type=int,
        default=602413,
        help="card identity answered to CID (default 602413, Turbo PMAC2; the IMAC-HX's own is unverified)",
    )
    p.add_argument("--verbose", action="store_true", help="log every command")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    import asyncio
    import contextlib
    import gc
    import logging
    import selectors

    from hw_adapter import realtime_priority
    from hw_adapter.server import PmacServer
    from hw_adapter.servo import ServoCore

    if args.rt_priority is not None:
        try:
            _check_rt_priority(args)
        except (ValueError, realtime_priority.RealtimePriorityError) as exc:
            print(f"wdpr-cosim pmac-sim: error: {exc}", file=sys.stderr)
            return 2

    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO, format="%(asctime)s %(message)s"
    )
    server = PmacServer(
        ServoCore(args.geometry, cid=args.cid),
        args.host,
        args.port,
        args.lockstep_port if args.lockstep else None,
    )

    async def main() -> None:
        # from here on: the servo core is built (imports, compiling) and nothing listens yet
        if args.rt_priority is not None:
            realtime_priority.set_fifo(args.rt_priority)
        await server.start(side_port=args.lockstep_port)
        gc.freeze()  # the start-up heap (numba, scipy) is never garbage: a full collection of it stalls a cycle by ms
        mode = f"{'lock-step' if args.lockstep else 'real-time'} (side channel on port {server.side_port})"
        print(
            f"simulated Turbo PMAC on {args.host}:{server.port}, {mode}, servo period "
            f"{server.core.servo_period_s * 1e3:.4f} ms, scheduling {realtime_priority.current().describe()}; "
            "Ctrl-C stops it",
            flush=True,
        )
        if args.lockstep:
            await asyncio.Event().wait()
        else:
            await server.run_realtime(spin=args.servo_clock == "spin")

    # select() takes its timeout in microseconds; epoll (asyncio's default) rounds it up to 1 ms,
    # which would bunch the servo cycles of the sleeping clock. A simulator has a few sockets.
    loop = asyncio.SelectorEventLoop(selectors.SelectSelector())
    try:
        loop.run_until_complete(main())
    except realtime_priority.RealtimePriorityError as exc:
        print(f"wdpr-cosim pmac-sim: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # the port is taken, or the address is not this machine's
        print(
            f"wdpr-cosim pmac-sim: error: cannot listen on {args.host} port {args.port} or {args.lockstep_port} "
            f"({exc.strerror or exc})",
            file=sys.stderr,
        )
        return 2
    except KeyboardInterrupt:
        # whoever read our output has gone (as `| head` does)
        with contextlib.suppress(BrokenPipeError):
            print(f"stopped after {server.core.cycles} servo cycles ({server.overruns} overruns)")
    finally:
        loop.close()
    return 0


def _check_rt_priority(args: argparse.Namespace) -> None:
    """SCHED_FIFO for this process's one thread (the servo loop and the sockets) is refused in
    lock-step (nothing there runs on the clock) and for a spinning loop under RT throttling."""
    from hw_adapter import realtime_priority

    realtime_priority.check_priority(args.rt_priority, "--rt-priority")
    if args.lockstep:
        raise ValueError(
            f"--rt-priority {args.rt_priority}: only in real-time mode (lock-step runs on no clock)"
        )
    if args.servo_clock == "spin" and (problem := realtime_priority.throttle_problem()):
        raise ValueError(f"--rt-priority {args.rt_priority} with --servo-clock spin: {problem}")
