"""Run one scenario: resolve components and connections, step them, log to MCAP."""

from __future__ import annotations

import difflib
import json
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from importlib import metadata as importlib_metadata
from pathlib import Path
from types import FrameType
from typing import Any, cast

from component_api.component import Component
from component_api.errors import ScenarioError, one_line
from fmu_runtime.build import REPO
from orchestrator.cosim.component_types import component_class
from orchestrator.cosim.fmu_component import FmuComponent, Messenger
from orchestrator.cosim.master import Master
from orchestrator.cosim.scenario import Scenario, check_wiring
from orchestrator.log.memory import MemoryLog
from orchestrator.log.reader import RunData
from orchestrator.log.writer_process import LogProcess
from wdpr.errors import WdprError

DIST = REPO / "dist"
# Ctrl-C and the progress bar are looked at every so many steps (a few ms at most)
STOP_CHECK_STEPS = 64
# with the live view: its 50 Hz need a look every 14 ms even at a real-time 0.885 ms tick
LIVE_CHECK_STEPS = 16
PACKAGES = ("wdpr-cosim", "numpy", "scipy", "numba", "fmpy", "pythonfmu", "mcap")


@dataclass
class RunResult:
    mcap_path: Path | None  # None: the run was kept in memory (run_data)
    steps: int
    wall_s: float
    startup_s: float
    run_data: RunData | None = None  # what the log reader would give back, for a run kept in memory
    error: Exception | None = None  # kept in memory: why the run stopped (raised otherwise)


def _did_you_mean(word: str, options: list[str]) -> str:
    close = difflib.get_close_matches(word, options, 1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def fmu_problem(name_or_path: str) -> str:
    """Why a scenario's ``fmu`` names no FMU (a missing file, a name this project does not
    build), or '': checked for every component before any FMU is built."""
    path = Path(name_or_path)
    if path.suffix == ".fmu":
        return "" if path.exists() else f"FMU {path} does not exist"
    from fmu_runtime.build_all import catalog

    names = sorted(script.stem for script, _, _ in catalog())
    if name_or_path in names:
        return ""
    return (
        f"FMU {name_or_path!r} is not one this project builds ({names}; or a path to an .fmu "
        f"file){_did_you_mean(str(name_or_path), names)}"
    )


def fmu_path(name_or_path: str) -> Path:
    """A packaged FMU by model name, or a path to an .fmu. A packaged FMU is (re)built into dist/
    when it is missing or was built from other sources than the current ones (an edit of
    ``wdpr/``, ``fmu_runtime/`` or its slave), so a run never steps stale physics."""
    problem = fmu_problem(name_or_path)
    if problem:
        raise ScenarioError([problem])
    path = Path(name_or_path)
    if path.suffix == ".fmu":
        return path
    from fmu_runtime.build import build_fmu, is_current
    from fmu_runtime.build_all import catalog

    sources = {script.stem: (script, table, docs) for script, table, docs in catalog()}
    script, table, docs = sources[name_or_path]
    built = DIST / f"{name_or_path}.fmu"
    if not is_current(built, script):
        why = "it is missing" if not built.exists() else "its sources changed since it was built"
        sys.stderr.write(f"building {built} ({why}) ...\n")
        build_fmu(script, table, DIST, docs if docs.exists() else None)
    return built


def component_settings(scenario: Scenario, variant: str | None) -> dict[str, dict]:
    """Each component's settings with the variant's overrides: an FMU's parameters, another
    component's options. What the components are built from, and what the log records."""
    overrides = scenario.variants.get(variant, {}) if variant else {}
    return {
        name: {
            **(spec.parameters if spec.type == "fmu" else spec.options),
            **overrides.get(name, {}),
        }
        for name, spec in scenario.components.items()
    }


def make_components(
    scenario: Scenario, variant: str | None, on_message: Messenger | None
) -> dict[str, Component]:
    """Every component of ``scenario`` (with ``variant``'s overrides), built, not started."""
    settings = component_settings(scenario, variant)
    problems = [
        f"components.{name}.fmu: {problem}"
        for name, spec in scenario.components.items()
        if spec.type == "fmu" and (problem := fmu_problem(spec.options["fmu"]))
    ]
    if problems:  # before any FMU is built
        raise ScenarioError(problems)
    components: dict[str, Component] = {}
    for name, spec in scenario.components.items():
        options = settings[name]
        if spec.type == "fmu":
            components[name] = FmuComponent(
                name, fmu_path(spec.options["fmu"]), options, on_message
            )
        else:
            # the signal blocks and the PMAC adapter take their options as one table
            make = cast("Callable[[str, dict[str, Any]], Component]", component_class(spec.type))
            components[name] = make(name, options)
    return components


def _git_revision() -> str:
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=REPO, capture_output=True, text=True, timeout=5
        )
        return out.stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def _versions() -> dict[str, str]:
    versions = {"python": sys.version.split()[0]}
    for p in PACKAGES:
        try:
            versions[p] = importlib_metadata.version(p)
        except importlib_metadata.PackageNotFoundError:
            versions[p] = "not installed"
    return versions


class Stopped(KeyboardInterrupt):
    """The run was stopped by a signal between two steps: SIGINT (Ctrl-C) or SIGTERM (``kill``,
    systemd, CI). A KeyboardInterrupt, so that everything that cleans up after Ctrl-C does so
    after SIGTERM too; ``signal_number`` says which, for the exit status (128 + it)."""

    def __init__(self, text: str, signal_number: int) -> None:
        super().__init__(text)
        self.signal_number = signal_number


class _StopRequest:
    """Ctrl-C and SIGTERM set a flag instead of raising wherever Python happens to be (often
    inside an FMU's own code, which would turn it into an fmi2Error); the loop stops between two
    steps. SIGTERM's default would end the process at once, with no report and the log left to
    the writer alone."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self) -> None:
        self.requested: int | None = None  # the signal that asked
        self._previous: dict[int, Any] = {}  # what signal.signal gave back (a handler or a code)

    def __enter__(self) -> _StopRequest:
        if threading.current_thread() is threading.main_thread():
            self._previous = {s: signal.signal(s, self._handle) for s in self.SIGNALS}
        return self

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        self.requested = signum

    def __exit__(self, *exc: BaseException | None) -> None:
        for s, previous in self._previous.items():
            signal.signal(s, previous)


def run_scenario(
    scenario: Scenario,
    out_mcap: Path | None,
    variant: str | None = None,
    on_message: Callable[[str, int, str], None] | None = None,
    on_progress: Callable[[float], None] | None = None,
    live: tuple[str, int] | None = None,
    on_live: Callable[[str], None] | None = None,
    beside_compiled_loop: Callable[[], None] | None = None,
) -> RunResult:
    """Run ``scenario`` (its ``variant``) and log it to ``out_mcap``, or, when that is None, keep
    the log in memory (orchestrator.log.memory): RunResult.run_data is then what the log reader
    would have read back. A failing component raises (CosimError) after the log is closed; kept
    in memory, the run returns instead, its error in RunResult.error (Ctrl-C still raises).
    ``live`` = (host, port): serve the run on a Foxglove WebSocket while it goes
    (orchestrator.log.live_view); ``on_live`` is told its URL once it listens.
    ``beside_compiled_loop`` is called once, after the first batch of steps, when the master's
    loop runs in C (it leaves the interpreter free: a caller can start work in a thread then)."""
    start = time.perf_counter()
    if out_mcap is None:
        return _run_in_memory(scenario, variant, on_message, on_progress, start)
    return _run(
        scenario,
        out_mcap,
        variant,
        on_message,
        on_progress,
        start,
        live=live,
        on_live=on_live,
        beside_compiled_loop=beside_compiled_loop,
    )


def _run_in_memory(
    scenario: Scenario,
    variant: str | None,
    on_message: Messenger | None,
    on_progress: Callable[[float], None] | None,
    start: float,
) -> RunResult:
    holder: dict = {}
    try:
        return _run(scenario, None, variant, on_message, on_progress, start, holder)
    except WdprError as exc:
        log = holder.get("log")
        data = log.run_data() if log is not None else None
        steps = (
            max(0, len(data.topics.get("/plant/state", {}).get("t", [])) - 1)
            if data is not None
            else 0
        )
        return RunResult(
            None,
            steps,
            time.perf_counter() - start,
            holder.get("startup", time.perf_counter() - start),
            data,
            exc,
        )


def _run(
    scenario: Scenario,
    out_mcap: Path | None,
    variant: str | None,
    on_message: Messenger | None,
    on_progress: Callable[[float], None] | None,
    start: float,
    holder: dict | None = None,
    live: tuple[str, int] | None = None,
    on_live: Callable[[str], None] | None = None,
    beside_compiled_loop: Callable[[], None] | None = None,
) -> RunResult:
    components = make_components(scenario, variant, on_message)
    links = check_wiring(scenario, {n: (c.inputs, c.outputs) for n, c in components.items()})
    master = Master(scenario, components, links)
    params = component_settings(scenario, variant)
    meta = {
        "run": {
            "scenario": scenario.name,
            "variant": variant or "",
            "description": scenario.description,
            "step_s": repr(scenario.step_s),
            "stop_time_s": repr(scenario.stop_time_s),
            "algorithm": scenario.algorithm,
            "order": json.dumps(scenario.order),
            "git_revision": _git_revision(),
            "started_at": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        },
        "parameters": {n: json.dumps(p) for n, p in params.items()},
        "versions": _versions(),
    }
    attachments = (
        {"SystemStructure.ssd": ("application/xml", scenario.text.encode())}
        if scenario.path.suffix == ".ssp"
        else {scenario.path.name: ("application/toml", scenario.text.encode())}
    )
    log_cm = (
        MemoryLog(meta, attachments, components, scenario.step_s, scenario.log_every, master.steps)
        if out_mcap is None
        else LogProcess(
            out_mcap,
            meta,
            attachments,
            components,
            scenario.step_s,
            scenario.log_every,
            scenario.chunk_compression,
            scenario.log_encoding,
        )
    )
    if holder is not None:
        holder["log"] = log_cm
    view = None
    if live is not None:
        from orchestrator.log.live_process import LivePublisher

        view = LivePublisher(components, scenario.step_s, *live, encoding=scenario.log_encoding)
        view.start()
        if on_live is not None:
            on_live(view.url)
    try:
        return _steps(
            scenario,
            master,
            components,
            log_cm,
            out_mcap,
            start,
            holder,
            view,
            on_progress,
            beside_compiled_loop,
        )
    finally:
        if view is not None:
            view.close()


def _steps(
    scenario: Scenario,
    master: Master,
    components: dict[str, Any],
    log_cm: Any,
    out_mcap: Path | None,
    start: float,
    holder: Any,
    view: Any,
    on_progress: Callable[[float], None] | None,
    beside_compiled_loop: Callable[[], None] | None = None,
) -> RunResult:
    # from before start-up: a SIGTERM then stops the run at its first step
    with _StopRequest() as stop, log_cm as log:
        try:
            master.initialize(0.0)
            reserved = set().union(*(c.reserved_cpus for c in components.values()))
            log.keep_off(reserved)
            if view is not None:
                view.keep_off(reserved)
            log.wait_ready()
            log.record(0, 0.0, initial=True)
            if view is not None:
                view.publish(0, 0.0, initial=True)
            startup = time.perf_counter() - start
            if holder is not None:
                holder["startup"] = startup
            check_every = max(
                1, min(STOP_CHECK_STEPS if view is None else LIVE_CHECK_STEPS, master.steps // 100)
            )
            next_progress = 0.01  # the progress bar moves in steps of 1 %

            def on_every(k: int, t: float) -> None:
                nonlocal next_progress, beside_compiled_loop
                if beside_compiled_loop is not None:  # called once, after the first batch
                    if master.loop_kind == "compiled":
                        beside_compiled_loop()
                    beside_compiled_loop = None
                if stop.requested is not None:
                    who = (
                        "the user (Ctrl-C)"
                        if stop.requested == signal.SIGINT
                        else signal.Signals(stop.requested).name
                    )
                    raise Stopped(
                        f"stopped by {who} after {k + 1} steps (t = {t + scenario.step_s:.4f} s)",
                        stop.requested,
                    )
                if view is not None:
                    view.maybe_publish(k, t)
                if on_progress is not None and (
                    (done := (k + 1) / master.steps) >= next_progress or k + 1 == master.steps
                ):
                    on_progress(done)
                    next_progress = done + 0.01

            outcome = {"status": "completed", "detail": ""}
            try:
                steps = master.run(log, on_every, check_every)
            except KeyboardInterrupt as exc:
                outcome = {"status": "interrupted", "detail": str(exc)}
                raise
            except Exception as exc:
                outcome = {"status": "failed", "detail": one_line(exc)}
                raise
        finally:
            try:
                master.terminate()
            finally:
                # what a component reports of its run (real-time timing)
                for name, comp in components.items():
                    report = comp.run_report()
                    if report is not None:
                        log.metadata(f"component.{name}", report)
                failed = sys.exc_info()[1]
                before = {
                    "status": "failed",
                    "detail": "before the first step" + (f": {one_line(failed)}" if failed else ""),
                }
                log.metadata("outcome", locals().get("outcome", before))
                if master.loop_kind:
                    log.metadata("master", {"loop": master.loop_kind})
    if out_mcap is None:
        return RunResult(None, steps, time.perf_counter() - start, startup, log_cm.run_data())
    return RunResult(Path(out_mcap), steps, time.perf_counter() - start, startup)
