"""``wdpr-cosim run [SCENARIO] [--out DIR]`` and ``wdpr-cosim report RUN.mcap``."""

from __future__ import annotations

import argparse
import importlib
import json
import re
import signal
import sys
import threading
import time
from pathlib import Path
from typing import TYPE_CHECKING

from component_api.errors import CosimError, one_line
from orchestrator.commands.arguments import tcp_port
from orchestrator.commands.run_summary import cut_short_note, figures_note, summary_lines
from orchestrator.log.reader import check_mcap_file
from orchestrator.report.ablation import ablation_lines, gap_shares
from wdpr.errors import WdprError

if TYPE_CHECKING:
    from orchestrator.cosim.scenario import Scenario

DEFAULT_SCENARIO = "paper-6dof"
EXIT_DIVERGED = 3
STATUS = {0: "ok", 1: "warning", 2: "discard", 3: "error", 4: "fatal"}
MESSAGES_SHOWN = 3  # of each kind of FMU message (the same text but for its numbers)
_NUMBERS = re.compile(r"\[[^\]]*\]|[-+]?\d[\d.eE+-]*")  # lists and numbers


NO_FIGURES_HELP = (
    "metrics.json and the summary only: no PNG figures (most of a report's time; matplotlib "
    "is then not loaded)"
)
ALL_FIGURES_HELP = (
    "the figures of both of the paper's sections (6-13 and 17-23), not only those of the "
    "section whose claims judge the run"
)


def _figure_options(parser: argparse.ArgumentParser) -> None:
    figures = parser.add_mutually_exclusive_group()
    figures.add_argument("--no-figures", action="store_true", help=NO_FIGURES_HELP)
    figures.add_argument("--all-figures", action="store_true", help=ALL_FIGURES_HELP)


def add_parsers(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "run", help=f"run a scenario (default {DEFAULT_SCENARIO}), log it, report it"
    )
    p.add_argument(
        "scenario",
        nargs="?",
        default=DEFAULT_SCENARIO,
        help="packaged scenario name, .toml path, or an SSP package (.ssp)",
    )
    p.add_argument(
        "--out", type=Path, help="output folder (default results/<scenario>-<timestamp>/)"
    )
    p.add_argument("--variant", help="run only this variant of a scenario that has variants")
    p.add_argument(
        "--quiet",
        action="store_true",
        help="no progress bar (drawn only on a terminal anyway) and no FMU messages",
    )
    _figure_options(p)
    p.add_argument(
        "--live", action="store_true", help="serve the run on a Foxglove WebSocket while it goes"
    )
    p.add_argument(
        "--live-port",
        type=tcp_port,
        default=8765,
        help="its port (default 8765, the app's; 0: any free port)",
    )
    p.add_argument(
        "--live-host",
        default="127.0.0.1",
        help="its address (default 127.0.0.1; another needs saying)",
    )
    p.set_defaults(handler=run)
    r = sub.add_parser("report", help="figures and metrics.json from a run log alone")
    r.add_argument("mcap", type=Path)
    r.add_argument("--out", type=Path, help="output folder (default: the log's folder)")
    _figure_options(r)
    r.set_defaults(handler=report)
    x = sub.add_parser(
        "export-ssp", help="a scenario as an SSP 1.0 package: its FMUs, parameters, connections"
    )
    x.add_argument("scenario", help="packaged scenario name or .toml path")
    x.add_argument("--variant", help="the variant to export (a scenario with variants needs one)")
    x.add_argument("--out", type=Path, help="the package (default <scenario>.ssp here)")
    x.set_defaults(handler=export_ssp_command)
    c = sub.add_parser(
        "recover", help="rewrite a log cut short (the run killed) as a complete MCAP file"
    )
    c.add_argument("mcap", type=Path)
    c.set_defaults(handler=recover)
    e = sub.add_parser("export", help="CSV files (one per topic) from a run log")
    e.add_argument("mcap", type=Path)
    e.add_argument("--out", type=Path, help="output folder (default: <log folder>/csv)")
    e.set_defaults(handler=export)


def _first_line(text: str) -> str:
    return text.splitlines()[0] if text else ""


def message_kind(component: str, status: int, text: str) -> str:
    """What an FMU message is about: its component, status and first line without its numbers."""
    return f"{component}:{status}:" + _NUMBERS.sub("#", _first_line(text))


_bar = {"open": False}  # whether the progress bar's line is unfinished on stderr


def _on_terminal(stream: object) -> bool:
    """Whether ``stream`` is a terminal: the progress bar redraws its line with carriage
    returns, which a file or a CI log would keep as one line of every redraw."""
    isatty = getattr(stream, "isatty", None)
    try:
        return bool(isatty()) if isatty is not None else False
    except ValueError:  # a closed stream
        return False


def _progress(fraction: float) -> None:
    filled = int(30 * fraction)
    sys.stderr.write(f"\r  [{'#' * filled}{'.' * (30 - filled)}] {100 * fraction:5.1f} %")
    sys.stderr.flush()
    _bar["open"] = fraction < 1.0
    if fraction >= 1.0:
        sys.stderr.write("\n")


class ReportPreload:
    """The report's modules (matplotlib and the figures: 0.4 s, and up to 1.5 s on a slow hour)
    imported in a thread while the master's compiled loop steps, which leaves the interpreter
    free (it releases the GIL for each batch of steps), instead of after the run, where the
    user waits for them. Not beside a loop in Python (a real-time PMAC run's): it would take
    the GIL from it. Joined before the report, so that the report's fork of its second figure
    process sees one thread."""

    def __init__(self, figures: bool = True) -> None:
        self._thread: threading.Thread | None = None
        self.modules = ["orchestrator.log.indexed", "orchestrator.report.write"]
        if figures:
            self.modules.append("orchestrator.report.figures")

    def start(self) -> None:
        if self._thread is None and any(name not in sys.modules for name in self.modules):
            self._thread = threading.Thread(
                target=_import_report, args=(self.modules,), name="report import", daemon=True
            )
            self._thread.start()

    def join(self) -> None:
        if self._thread is not None:
            self._thread.join()


# While the import runs, the master's thread waits for the GIL at the end of each batch of steps
# until the import thread gives it up: after the switch interval, 5 ms by default, against about
# 1.3 ms for a batch of 64 steps. A short interval for the import's time gives it back sooner.
PRELOAD_SWITCH_INTERVAL_S = 2e-4
# The import thread's nice above the master's (Linux's nice is a thread's): the loop, the import
# and the log writer make three busy threads on two cores, and at equal priority the import took
# the loop's core for part of its time. Measured (2026-12-23, the whole `wdpr-cosim run` in 27
# alternating pairs): faster in 18 of them; in the last ten the medians were 2.85 against 2.87 s
# and the slowest 3.20 against 4.00 s (it takes off the slow tail more than the median). Not
# far below the writer's (10 too): a thread holding the GIL is not left waiting for a core.
PRELOAD_NICE = 10


def _import_report(modules: list[str]) -> None:
    from orchestrator.log.writer_process import lower_thread_priority  # loaded by the run

    lower_thread_priority(threading.get_native_id(), PRELOAD_NICE)
    interval = sys.getswitchinterval()
    sys.setswitchinterval(PRELOAD_SWITCH_INTERVAL_S)
    try:
        if "orchestrator.report.figures" in modules:  # this command's process draws them
            from orchestrator.report.matplotlib_loading import load_matplotlib_without_set_docs

            load_matplotlib_without_set_docs()
        for name in modules:
            importlib.import_module(name)
    finally:
        sys.setswitchinterval(interval)


def _end_bar() -> None:
    """End the progress bar's line, if it is showing (it is drawn again at its next move)."""
    if _bar["open"]:
        sys.stderr.write("\n")
        _bar["open"] = False


def _stdout_line(line: str) -> None:
    """A line on stdout now (below the progress bar if it is showing), for a reader that waits on it."""
    _end_bar()
    print(line, flush=True)


def _message_line(line: str) -> None:
    """A line on stderr, below the progress bar if it is showing."""
    _end_bar()
    sys.stderr.write(line + "\n")


def _run_one(
    scenario: Scenario,
    out: Path,
    variant: str | None,
    quiet: bool,
    live: tuple[str, int] | None = None,
    more: bool = False,
    figures: bool = True,
    every_figure: bool = False,
) -> tuple[int, dict]:
    """One run and its report (``figures``: with its PNG figures, ``every_figure``: both of the
    paper's sections'); ``more``: another run follows, whose log writer starts while this one's
    report is made."""
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise WdprError(f"--out {out}: cannot create the output folder ({exc.strerror})") from exc
    mcap_path = out / "run.mcap"
    label = scenario.name + (f" [{variant}]" if variant else "")
    print(
        f"running {label}: {scenario.stop_time_s:g} s at {scenario.step_s * 1e3:g} ms steps -> {mcap_path}"
    )
    code = 0
    seen: dict[str, int] = {}  # a kind of message (its text without numbers) -> how many came

    def on_message(component: str, status: int, text: str) -> None:
        if quiet or status < 1:
            return
        kind = message_kind(component, status, text)
        seen[kind] = count = seen.get(kind, 0) + 1
        if count <= MESSAGES_SHOWN:
            more = (
                " (further messages like this one are not shown)" if count == MESSAGES_SHOWN else ""
            )
            _message_line(f"  [{component} {STATUS.get(status, status)}] {_first_line(text)}{more}")

    from orchestrator.cosim.run import run_scenario

    preload = ReportPreload(figures)
    try:
        result = run_scenario(
            scenario,
            mcap_path,
            variant,
            on_message,
            None if quiet or not _on_terminal(sys.stderr) else _progress,
            live,
            lambda url: _stdout_line(
                f"  live view: {url} (Foxglove app: Open connection, Foxglove WebSocket)"
            ),
            beside_compiled_loop=preload.start,
        )
        print(
            f"  {result.steps} steps in {result.wall_s:.2f} s (start-up {result.startup_s:.2f} s), "
            f"real-time factor {scenario.stop_time_s / max(result.wall_s - result.startup_s, 1e-9):.1f}"
        )
    except CosimError as exc:
        _end_bar()
        print(f"  STOPPED: {one_line(exc)}")
        code = EXIT_DIVERGED
    # Ctrl-C or SIGTERM (orchestrator.cosim.run.Stopped), between two steps
    except KeyboardInterrupt as exc:
        _end_bar()
        number = getattr(exc, "signal_number", signal.SIGINT)
        if not mcap_path.exists():  # stopped during start-up, before the log was opened
            print(
                f"  interrupted by {signal.Signals(number).name} during start-up: no step ran, no log to report"
            )
            return 128 + number, {}
        print(
            f"  interrupted by {signal.Signals(number).name}: the log was closed properly; reporting what ran"
        )
        code = 128 + number
    if more:
        from orchestrator.log.writer_spawn import start_spare

        start_spare()
    preload.join()
    from orchestrator.log.writer_process import join_exited_writers
    from orchestrator.report.write import write_report

    join_exited_writers()  # its thread gone, the report may fork its second figure process

    def summary(metrics: dict) -> None:
        for line in summary_lines(label, metrics):
            print(line, flush=True)

    metrics, written = write_report(
        mcap_path, out, figures=figures, on_metrics=summary, every_figure=every_figure
    )
    print(f"  wrote {mcap_path}, {out / 'metrics.json'} and {figures_note(written, figures)}")
    return code, metrics


def _cold_kernel_cache() -> Path | None:
    """The kernel cache's folder if it holds no compiled kernel yet: the first run after an
    install, or after an edit of the kernels' sources (wdpr.jit names the folder by their
    digest), compiles them all before its first step, half a minute or more. None otherwise, and
    where nothing is compiled (NUMBA_DISABLE_JIT=1) or cached (no home folder)."""
    import fmu_runtime.native  # noqa: F401  (the FMUs' steps key the cache on its source too)
    from wdpr.jit import config, kernel_cache_dir

    folder = kernel_cache_dir()
    if folder is None or config.DISABLE_JIT or any(folder.glob("*/*.nbi")):
        return None
    return folder


def check_variant(scenario: Scenario, variant: str | None) -> None:
    """A WdprError naming the variant and the scenario's variants, if it has no such variant."""
    if variant and variant not in scenario.variants:
        raise WdprError(
            f"scenario {scenario.name} has no variant {variant!r}; "
            + (
                f"variants: {sorted(scenario.variants)}"
                if scenario.variants
                else "it has no variants"
            )
        )


def run(args: argparse.Namespace) -> int:
    # (its log writer was started by orchestrator.commands.cli.main, before the imports)
    from orchestrator.cosim.run import make_components
    from orchestrator.cosim.scenario import check_wiring, load_scenario

    if str(args.scenario).endswith(".ssp"):
        from orchestrator.ssp.load import load_ssp

        scenario = load_ssp(Path(args.scenario))
    else:
        scenario = load_scenario(args.scenario)
    stamp = time.strftime("%Y%m%d-%H%M%S")
    out = args.out or Path("results") / f"{scenario.name}-{stamp}"
    variants: list[str | None] = (
        [args.variant] if args.variant else (list(scenario.variants) or [None])
    )
    check_variant(scenario, args.variant)
    cold = _cold_kernel_cache()  # asked before the components compile their first kernels
    # every component built (not started) and wired: a bad parameter is exit 2, before
    for variant in variants:
        components = make_components(scenario, variant, None)  # any output folder or "running" line
        check_wiring(scenario, {n: (c.inputs, c.outputs) for n, c in components.items()})
    if cold is not None:
        print(
            "compiling the numba kernels before the first step: the first run after an install "
            f"or an edit of their sources (half a minute or more); cached in {cold}"
        )
    results: dict[str, dict] = {}  # variant name -> its metrics
    worst = 0
    for i, variant in enumerate(variants):
        code, metrics = _run_one(
            scenario,
            out / variant if variant and len(variants) > 1 else out,
            variant,
            args.quiet,
            (args.live_host, args.live_port) if args.live else None,
            more=i + 1 < len(variants),
            figures=not args.no_figures,
            every_figure=args.all_figures,
        )
        results[variant or scenario.name] = metrics
        worst = max(worst, code)
    if len(variants) > 1:
        for line in ablation_lines(results):
            print(line)
        (out / "ablation.json").write_text(
            json.dumps(
                {
                    "variants": {
                        v: {
                            "outcome": m.get("outcome"),
                            "axes": m.get("axes"),
                            "torque": m.get("torque"),
                        }
                        for v, m in results.items()
                    },
                    "gap_shares": gap_shares(results),
                },
                indent=2,
            )
            + "\n"
        )
    return worst


def report(args: argparse.Namespace) -> int:
    check_mcap_file(args.mcap)
    out = args.out or args.mcap.parent
    from orchestrator.report.figure_processes import take_spare
    from orchestrator.report.write import write_report

    def summary(metrics: dict) -> None:
        for line in cut_short_note(
            args.mcap, metrics["log_complete"], metrics.get("log_reaches_s")
        ) + summary_lines(args.mcap.name, metrics):
            print(line, flush=True)

    if args.no_figures:
        _, written = write_report(args.mcap, out, figures=False, on_metrics=summary)
    else:
        # forked at the command's start (orchestrator.commands.cli): it loads matplotlib while
        # this process reads the log
        with take_spare() as worker:
            _, written = write_report(
                args.mcap, out, worker, on_metrics=summary, every_figure=args.all_figures
            )
    print(f"wrote {out / 'metrics.json'} and {figures_note(written, not args.no_figures)}")
    return 0


def export(args: argparse.Namespace) -> int:
    check_mcap_file(args.mcap)
    out = args.out or args.mcap.parent / "csv"
    from orchestrator.report.write import export_csv

    written, complete, duration = export_csv(args.mcap, out)
    for line in cut_short_note(args.mcap, complete, duration):
        print(line)
    for path in written:
        print(f"wrote {path}")
    return 0


def export_ssp_command(args: argparse.Namespace) -> int:
    from orchestrator.cosim.scenario import load_scenario
    from orchestrator.ssp.export import export_ssp

    scenario = load_scenario(args.scenario)
    check_variant(scenario, args.variant)
    name = scenario.name + (f"-{args.variant}" if args.variant else "")
    out = export_ssp(scenario, args.variant, args.out or Path(f"{name}.ssp"))
    print(f"wrote {out} ({len(scenario.components)} components)")
    return 0


def recover(args: argparse.Namespace) -> int:
    from orchestrator.log.recover import recover_log

    result = recover_log(args.mcap)
    reach = (
        "no message"
        if result.covers_s is None
        else f"t = {result.covers_s[0]:.4f} .. {result.covers_s[1]:.4f} s"
    )
    if result.kept_as is None:
        print(f"{args.mcap} is complete ({result.messages} messages, {reach}): nothing to recover")
    else:
        print(
            f"recovered {result.messages} messages ({reach}) into {result.path}; the cut original is {result.kept_as}"
        )
    return 0
