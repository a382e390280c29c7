"""Run a scenario headless: build the plant, check the design, step with the controllers, measure.

``run_scenario`` is the one entry point; ``compare`` runs the adaptation-off and -on arms
of one scenario (built from the same document, so they cannot drift apart).
"""

from __future__ import annotations

import contextlib
import math
import os
import signal
import sys
import threading
import time
from dataclasses import dataclass, field

import mujoco
import numpy as np

from mjbench.adverse.monitors import Event, RunMonitor
from mjbench.control.from_scenario import communication_graph, design_report
from mjbench.errors import MjbenchInputError
from mjbench.platform.builder import build_plant
from mjbench.scenario.schema import Scenario
from mjbench.sim.callbacks import control_callback
from mjbench.sim.dispatcher import AdaptationSchedule, NetworkDispatcher
from mjbench.sim.metrics import TimeSeries, compute_metrics
from mjbench.sim.recorder import Recorder


@dataclass(frozen=True)
class RunResult:
    """What one run produced.

    Attributes:
        scenario: the scenario as run.
        series: the recorded signals.
        metrics: the metrics object (see :mod:`mjbench.sim.metrics`).
        design: the design-check report (``NetworkDesignReport.to_dict()``).
        wall_time_s: wall-clock time of the stepping loop (s).
        steps: physics steps taken.
    """

    scenario: Scenario
    series: TimeSeries
    metrics: dict
    design: dict
    wall_time_s: float
    steps: int
    events: tuple = ()
    ended: dict = field(default_factory=dict)
    implementation: str = "reference"
    law: str = "thesis"
    law_settings: dict = field(default_factory=dict)


def with_adaptation(scenario: Scenario, mode: str) -> Scenario:
    """The same scenario with ``adaptation.mode`` replaced."""
    return scenario.model_copy(update={"adaptation": scenario.adaptation.model_copy(update={"mode": mode})})


def check_design(scenario: Scenario) -> dict:
    """The design report; refuse a scenario that violates a check unless ``design.force``."""
    report = design_report(scenario)
    violations = report.violations()
    if violations and not scenario.design.force:
        raise MjbenchInputError(
            f"scenario {scenario.name!r} fails its design checks: " + "; ".join(violations)
            + " (set design.force: true to run it anyway)"
        )
    return report.to_dict()


@dataclass(frozen=True)
class RunContext:
    """What a sink (a log writer, a live view) is told when a run starts."""

    scenario: Scenario
    plant: object
    names: tuple[str, ...]
    design: dict
    record_every: int
    laws: tuple = ()
    law: str = "thesis"
    law_settings: dict = field(default_factory=dict)


@dataclass(frozen=True)
class RunStatus:
    """How a run ended: ``completed``, ``interrupted`` (Ctrl-C, a signal) or ``failed`` (an exception)."""

    state: str
    time_s: float
    reason: str = ""


class RunInterrupted(RuntimeError):
    """The run was stopped before its end (KeyboardInterrupt / SIGTERM); ``status`` says where."""

    def __init__(self, status: RunStatus):
        super().__init__(f"run stopped at t = {status.time_s:.3f} s: {status.reason}")
        self.status = status

    def __reduce__(self):  # so that it travels back from a worker process intact
        return (RunInterrupted, (self.status,))


def make_dispatcher(scenario: Scenario, plant, graph, agents, schedule):
    """The controller implementation the scenario asks for (``controller.implementation``).

    ``agents``: set-up laws by agent name (:func:`mjbench.laws.make_laws`), or bare
    DistributedAdaptiveAgents (the thesis law). ``auto`` takes the compiled kernel when it
    implements these laws exactly (:func:`mjbench.fast.laws.kernel_agents`) and builds,
    else the Python dispatcher (saying why once on stderr when the compiler is missing).
    ``fast`` refuses a law the kernel does not implement: nothing runs silently as another law.
    """
    choice = scenario.controller.implementation
    if choice == "reference":
        return NetworkDispatcher(scenario, plant, graph, agents, schedule)
    from mjbench.fast.laws import kernel_agents

    compiled, reason = kernel_agents(agents)
    if compiled is None:
        if choice == "fast":
            raise MjbenchInputError(f"controller.implementation: fast: {reason}; use implementation: auto or reference")
        return NetworkDispatcher(scenario, plant, graph, agents, schedule)
    from mjbench.fast.build import FastPathUnavailable  # no compiler needed to import this

    try:
        from mjbench.fast.dispatcher import FastNetworkDispatcher

        return FastNetworkDispatcher(scenario, plant, graph, compiled, schedule)
    except FastPathUnavailable as error:  # no compiler, no libmujoco: not an import bug, which must show
        if choice == "fast":
            raise MjbenchInputError(f"controller.implementation: fast is not available ({error})") from None
        _warn_once(f"mjbench: the compiled controller is not available, using the reference one ({error})")
        return NetworkDispatcher(scenario, plant, graph, agents, schedule)


_warned: set[str] = set()


def _warn_once(message: str) -> None:
    if message not in _warned:
        _warned.add(message)
        print(message, file=sys.stderr)


def _kernel_or_none():
    """The compiled kernel (the run monitor's quick look), or None without a C compiler (numpy then)."""
    try:
        from mjbench.fast.build import load_kernel

        return load_kernel()
    except ImportError:  # FastPathUnavailable: no C compiler
        return None


def run_scenario(scenario: Scenario, *, progress: bool | None = None, sinks: tuple = (),
                 progress_label: str | None = None, progress_line: int = 0, law=None) -> RunResult:
    """Simulate the scenario for ``duration`` seconds with the controllers at the MuJoCo step.

    ``progress`` shows a bar of simulated steps on stderr (default: when stderr is a
    terminal), labelled ``progress_label`` (default: the scenario's name) on terminal line
    ``progress_line`` (runs in parallel processes each take their own line).

    ``sinks`` get ``start(RunContext)``, ``record(dispatcher, data)`` at every record instant
    (after the in-memory recorder) and ``finish(RunStatus)`` however the run ends, so a log
    written as the run goes is closed cleanly on Ctrl-C, a signal or an exception.

    ``law``: the control law (a registered name, a :class:`mjbench.laws.Law` subclass or a
    configured instance, deep-copied per agent); default the scenario's ``controller.law``.
    """
    from mjbench.laws.api import law_label
    from mjbench.laws.build import make_laws

    design = check_design(scenario)
    plant = build_plant(scenario)
    graph = communication_graph(scenario)
    agents = make_laws(scenario, law)
    first = next(iter(agents.values()))
    law_name, law_settings = law_label(first), first.settings()
    schedule = AdaptationSchedule(scenario.adaptation.mode, scenario.adaptation.switch_time_s)
    dispatcher = make_dispatcher(scenario, plant, graph, agents, schedule)
    data = plant.make_data()
    dispatcher.start(data)
    n_steps = int(round(scenario.duration / scenario.physics.timestep_s))
    n_ticks = n_steps // scenario.control_substeps
    record_every = scenario.record_every
    context = RunContext(scenario, plant, dispatcher.names, design, record_every, tuple(dispatcher.agents), law_name,
                         law_settings)
    for sink in sinks:
        sink.start(context)
    # the record store: the compiled kernel's own rows (no Python per tick) or the Python recorder;
    # sinks with ``advance`` (the run log) encode its rows a block at a time between chunks of steps
    blocks = [sink for sink in sinks if hasattr(sink, "advance")]
    per_record = [sink for sink in sinks if not hasattr(sink, "advance")]
    compiled = hasattr(dispatcher, "attach_log")
    if compiled:
        dispatcher.attach_log(n_ticks // record_every + 1, record_every, full=bool(blocks))
        store = dispatcher.records() if blocks else None
        recorded = store.series if blocks else dispatcher.log_series
    else:
        store = Recorder(plant, dispatcher.names, n_ticks, record_every, data, full=bool(blocks))
        recorded = store.series
    if per_record or not compiled:
        recorder = None if compiled else store

        def on_tick(d) -> None:
            if recorder is not None:
                recorder(d)
            if per_record and d.last_tick % record_every == 0:
                for sink in per_record:
                    sink.record(d, data)

        dispatcher.on_tick = on_tick
    bar = _progress_bar(n_steps, progress_label or scenario.name, progress, progress_line)
    safety = scenario.safety
    monitor = RunMonitor(plant, dispatcher.names, safety, scenario.platform.motor.voltage_limit_v, kernel=_kernel_or_none())
    check_every = max(1, int(round(safety.check_period_s / scenario.physics.timestep_s)))
    events: list[Event] = []
    model = plant.model
    status = RunStatus("failed", 0.0, "did not start")
    start = time.perf_counter()
    steps_taken = 0
    faults_forwarded = 0
    try:
        with control_callback(dispatcher), _deferred_interrupts() as interrupted:
            stop_reason = ""
            if os.environ.get("MJBENCH_TRACE_START"):  # mjbench bench --pipeline: when the first step starts
                print(f"mjbench-trace first-step {time.time()!r}", file=sys.stderr, flush=True)
            while steps_taken < n_steps:
                chunk = min(check_every, n_steps - steps_taken)
                mujoco.mj_step(model, data, chunk)  # the controller ticks inside, keyed on sim time
                steps_taken += chunk
                for sink in blocks:
                    sink.advance(store)
                if interrupted or getattr(dispatcher, "interrupted", False):
                    raise KeyboardInterrupt  # Ctrl-C / SIGTERM arrived during the chunk
                if chunk == check_every:
                    new = monitor.check(round(float(data.time), 9), data) + _nonfinite_commands(dispatcher, law_name)
                    if dispatcher.faults is not None and len(dispatcher.faults.events) > faults_forwarded:
                        fresh = dispatcher.faults.events[faults_forwarded:]
                        faults_forwarded = len(dispatcher.faults.events)
                        for sink in sinks:
                            for e in fresh:
                                getattr(sink, "event", lambda _: None)(Event(e.time_s, e.kind, e.target, e.fault))
                    if new:
                        events.extend(new)
                        for sink in sinks:
                            for event in new:
                                getattr(sink, "event", lambda e: None)(event)
                        stop_reason = stop_reason_of(new, safety)
                        if stop_reason:
                            break
                if bar is not None:
                    bar.update(chunk)
        if stop_reason:
            status = RunStatus("stopped", round(float(data.time), 9), stop_reason)
        else:
            status = RunStatus("completed", round(float(data.time), 9))
    except KeyboardInterrupt:
        status = RunStatus("interrupted", float(data.time), "interrupted (Ctrl-C or a termination signal)")
        raise RunInterrupted(status) from None
    except BaseException as error:
        status = RunStatus("failed", float(data.time), f"{type(error).__name__}: {error}")
        raise
    finally:
        if bar is not None:
            bar.close()
        for sink in sinks:
            sink.finish(status)
    wall = time.perf_counter() - start
    series = recorded()
    if series.law != law_name:  # the compiled log does not know the law's name
        import dataclasses

        series = dataclasses.replace(series, law=law_name)
    if dispatcher.faults is not None:
        events.extend(Event(e.time_s, e.kind, e.target, e.fault) for e in dispatcher.faults.events)
    metrics, events = summarize_run(scenario, series, events, status, float(data.time))
    implementation = "reference" if isinstance(dispatcher, NetworkDispatcher) else "fast"
    return RunResult(scenario, series, metrics, design, wall, steps_taken, events, metrics["ended"], implementation,
                     law_name, law_settings)


def _nonfinite_commands(dispatcher, law_name: str) -> list[Event]:
    """A ``nonfinite`` event naming the law and agent whose latest voltage is NaN or inf (MuJoCo
    would zero it with a warning; the run stops on it like on a non-finite state)."""
    commanded = dispatcher.commanded_voltages()
    if commanded is None or math.isfinite(sum(commanded)):  # a NaN or inf makes the sum non-finite
        return []
    k = int(np.flatnonzero(~np.isfinite(commanded))[0])
    t = float(dispatcher.latest.time_s)
    return [Event(round(t, 9), "nonfinite", dispatcher.names[k],
                  f"law {law_name!r} returned voltage {commanded[k]} for agent {dispatcher.names[k]!r} at t = {t:.3f} s")]


def summarize_run(scenario: Scenario, series: TimeSeries, events: list[Event], status: RunStatus,
                  reached_s: float) -> tuple[dict, tuple[Event, ...]]:
    """The metrics object of a finished run (with its ``events`` and ``ended``) and its events
    in time order: the monitor's and faults' events plus ``adaptation_on`` if the switch time
    (``adaptation.mode: switch``) was passed before ``reached_s`` [s]. A run that did not
    complete is measured over what was simulated. Shared by the runner and the batched path
    (:meth:`mjbench.batch.MonteCarlo.run_monitored`), so both give the same object."""
    events = list(events)
    adapts = series.adaptation_on.any() if len(series.adaptation_on) else True  # not for a law without adaptation
    if scenario.adaptation.mode == "switch" and scenario.adaptation.switch_time_s < reached_s and adapts:
        events.append(Event(scenario.adaptation.switch_time_s, "adaptation_on", "", "adaptive augmentation switched on"))
    events.sort(key=lambda e: e.time_s)
    t0, t1 = scenario.analysis_window_s
    if status.state != "completed":  # metrics over what was simulated
        t1 = min(t1, float(series.time_s[-1]) if len(series.time_s) else 0.0)
    window = (t0, t1) if t1 > t0 else (0.0, t1)
    metrics = compute_metrics(series, window, scenario.platform.motor.voltage_limit_v)
    metrics["events"] = [e.to_dict() for e in events]
    metrics["ended"] = {"state": status.state, "time_s": status.time_s, "reason": status.reason}
    metrics["law"] = {"name": series.law}  # the fields' summary is added where they were recorded (write_run)
    return metrics, tuple(events)


@contextlib.contextmanager
def _deferred_interrupts():
    """While stepping, SIGINT and SIGTERM only raise a flag (a list that becomes non-empty),
    which the loop checks between chunks of steps. An exception raised by a signal handler in
    the middle of a control callback (Python or C-called) would otherwise be lost or tear the
    step apart. Handlers set to ignore stay ignored; outside the main thread nothing changes."""
    caught: list[int] = []
    if threading.current_thread() is not threading.main_thread():
        yield caught
        return
    previous = {}
    for signum in (signal.SIGINT, signal.SIGTERM):
        handler = signal.getsignal(signum)
        if handler is not signal.SIG_IGN:
            previous[signum] = signal.signal(signum, lambda number, frame: caught.append(number))
    try:
        yield caught
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


def stop_reason_of(events: list[Event], safety) -> str:
    """The reason to stop now, or "" (a non-finite state always stops; others by ``safety``)."""
    for event in events:
        if event.kind == "nonfinite":
            return event.detail if event.agent else f"non-finite plant state at t = {event.time_s:.3f} s"
        if safety.on_failure == "stop" and event.kind in safety.failures:
            return f"{event.kind} {event.agent} at t = {event.time_s:.3f} s ({event.detail})".replace("  ", " ")
    return ""


def _progress_bar(total: int, name: str, progress: bool | None, line: int = 0):
    if progress is None:
        progress = sys.stderr.isatty()
    if not progress:
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc=name, unit="step", unit_scale=True, file=sys.stderr, leave=False,
                position=line, mininterval=0.5)


def comparison_arms(scenario: Scenario, arms=None) -> dict[str, Scenario]:
    """The arms of :func:`compare` by label (:mod:`mjbench.laws.arms`): default the thesis law
    with adaptation off, and on as the scenario says (or from t = 0). ``arms``: a list of
    :class:`~mjbench.laws.arms.Arm` or an ``--arms`` string."""
    from mjbench.laws.arms import arm_scenarios, parse_arms

    if arms is None or isinstance(arms, str):
        arms = parse_arms(arms)
    return arm_scenarios(scenario, list(arms))


RUNNER_MODULES = ("mjbench.runner",)
"""What the pool's fork server imports before it forks workers (:class:`mjbench.workers.WorkerPool`)."""


def _run_in_worker(scenario: Scenario, progress: bool, label: str, line: int) -> RunResult:
    """One run of :func:`run_many` (in a worker, or in this process with ``jobs`` 1); a Ctrl-C
    or SIGTERM that stopped it goes on as ``KeyboardInterrupt`` (the pool's signal rule)."""
    try:
        return run_scenario(scenario, progress=progress, progress_label=label, progress_line=line)
    except RunInterrupted:
        raise KeyboardInterrupt from None


def run_many(scenarios: dict[str, Scenario], *, jobs: int = 2, progress: bool | None = None) -> dict[str, RunResult]:
    """Run several scenarios, in ``jobs`` worker processes when > 1 (each has its own mjcb_control;
    :class:`mjbench.workers.WorkerPool` and its signal rule: Ctrl-C or SIGTERM stops every run and
    raises ``KeyboardInterrupt``). Returns the results by name, in the order given."""
    from mjbench.workers import WorkerPool

    for scenario in scenarios.values():
        check_design(scenario)  # refuse before starting any process
    jobs = min(jobs, len(scenarios))
    show = sys.stderr.isatty() if progress is None else progress
    with WorkerPool(jobs, preload=RUNNER_MODULES) as pool:
        for line, (name, scenario) in enumerate(scenarios.items()):
            pool.submit(name, _run_in_worker, scenario, show if jobs > 1 else progress, name, line % max(jobs, 1))
        return {done.key: done.result() for done in pool.results(ordered=True)}


def compare(scenario: Scenario, *, jobs: int = 2, progress: bool | None = None, arms=None) -> dict[str, RunResult]:
    """Run the arms (default: adaptation off, on) and return their results by arm label."""
    return run_many(comparison_arms(scenario, arms), jobs=jobs, progress=progress)
