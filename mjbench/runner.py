"""Run a scenario headless: build the plant, check the design, step with the controllers, measure.

``run_scenario`` is the one entry point; ``compare`` runs the adaptation-off and -on arms
of one scenario (built from the same document, so they cannot drift apart).
"""

from __future__ import annotations

from typing import Callable

import os
import sys
import time
from dataclasses import dataclass, field

from mjbench.scenario.schema import Scenario
from mjbench.sim.callbacks import control_callback
from mjbench.sim.metrics import TimeSeries
from mjbench.stepping.core import RunCore, check_design, deferred_interrupts, make_dispatcher, prepare_run
from mjbench.stepping.status import RunContext, RunInterrupted, RunStatus
from mjbench.stepping.watch import stop_reason_of, summarize_run

__all__ = ["RunResult", "RunContext", "RunStatus", "RunInterrupted", "run_scenario", "check_design", "make_dispatcher",
           "summarize_run", "stop_reason_of", "with_adaptation", "comparison_arms", "run_many", "compare"]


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


def run_scenario(scenario: Scenario, *, progress: bool | None = None, sinks: tuple = (),
                 progress_label: str | None = None, progress_line: int = 0, law=None,
                 while_stepping: Callable[[], None] | None = None) -> RunResult:
    """Simulate the scenario for ``duration`` seconds with the controllers at the MuJoCo step.

    ``progress`` shows a bar of simulated steps on stderr (default: when stderr is a
    terminal), labelled ``progress_label`` (default: the scenario's name) on terminal line
    ``progress_line`` (runs in parallel processes each take their own line).

    ``sinks`` (:class:`mjbench.stepping.protocols.Sink`) get ``start(RunContext)``,
    ``advance(store)`` after every chunk of steps, ``event(event)`` for each event as it is
    found and ``finish(RunStatus)`` however the run ends, so a log written as the run goes is
    closed cleanly on Ctrl-C, a signal or an exception.

    ``law``: the control law (a registered name, a :class:`mjbench.laws.Law` subclass or a
    configured instance, deep-copied per agent); default the scenario's ``controller.law``.

    ``while_stepping()`` is called once, after the first chunk of steps: the place to start
    work that should overlap the stepping (``mjbench run`` imports matplotlib in a thread).

    The stepping is :class:`mjbench.stepping.core.RunCore`'s (shared with the learning
    environments; the Monte Carlo batch shares its watch).
    """
    from mjbench.sim.dispatcher import NetworkDispatcher

    parts = prepare_run(scenario, law)
    dispatcher = parts.dispatcher
    data = parts.plant.make_data()
    dispatcher.start(data)
    core = RunCore(scenario, parts, data, sinks=sinks)
    core.start()
    bar = _progress_bar(core.n_steps, progress_label or scenario.name, progress, progress_line)
    status = RunStatus("failed", 0.0, "did not start")
    start = time.perf_counter()
    try:
        with control_callback(dispatcher), deferred_interrupts() as interrupted:
            if os.environ.get("MJBENCH_TRACE_START"):  # mjbench bench --pipeline: when the first step starts
                print(f"mjbench-trace first-step {time.time()!r}", file=sys.stderr, flush=True)
            core.advance(core.n_steps, interrupted=interrupted, on_chunk=_on_chunk(bar, while_stepping))
        status = core.watch.status(float(data.time))
    except KeyboardInterrupt:
        status = RunStatus("interrupted", float(data.time), "interrupted (Ctrl-C or a termination signal)")
        _close(core, bar, status)
        raise RunInterrupted(status) from None
    except BaseException as error:
        status = RunStatus("failed", float(data.time), f"{type(error).__name__}: {error}")
        _close(core, bar, status)
        raise
    wall = time.perf_counter() - start
    try:
        series, metrics, events, scheduled = core.summary(status)
    except BaseException:
        _close(core, bar, status)
        raise
    _close(core, bar, status, scheduled)
    implementation = "reference" if isinstance(dispatcher, NetworkDispatcher) else "fast"
    return RunResult(scenario, series, metrics, parts.design, wall, core.steps, events, metrics["ended"], implementation,
                     parts.law, parts.law_settings)


def _on_chunk(bar, once: Callable[[], None] | None):
    """What runs after each chunk of steps: the progress bar's update, and ``once()`` after the first."""
    if once is None:
        return None if bar is None else bar.update
    pending = [once]

    def after(steps: int) -> None:
        if pending:
            pending.pop()()
        if bar is not None:
            bar.update(steps)

    return after


def _close(core: RunCore, bar, status: RunStatus, scheduled=()) -> None:
    if bar is not None:
        bar.close()
    core.close(status, scheduled)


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
