"""One run on one ``MjData``: the dispatcher the scenario asks for, its record store, the
sinks, the watch, and stepping in chunks between the watch's checks.

:func:`prepare_run` builds the parts of a run of a scenario (design checks, plant, laws,
dispatcher); :class:`RunCore` steps them. :func:`mjbench.runner.run_scenario` runs a core to
the end with the dispatcher installed as ``mjcb_control``; the PettingZoo environment
(:mod:`mjbench.envs.parallel`) makes a core around its own split dispatcher and advances it
one control period per ``step``. Both get the same checks, events, stop rule and summary.
"""

from __future__ import annotations

import contextlib
import ctypes
import dataclasses
import signal
import sys
import threading
from dataclasses import dataclass
from typing import Callable, Sequence

import mujoco

from mjbench.adverse.monitors import Event
from mjbench.control.network_setup import design_report
from mjbench.errors import MjbenchInputError
from mjbench.platform.builder import build_plant
from mjbench.scenario.parts import ScenarioParts, resolve
from mjbench.sim.dispatcher import AdaptationSchedule, NetworkDispatcher
from mjbench.sim.metrics import TimeSeries
from mjbench.stepping.protocols import Dispatcher, Sink
from mjbench.stepping.status import RunContext, RunStatus
from mjbench.stepping.watch import RunWatch, fault_events


def check_design(scenario, resolved: ScenarioParts | None = None) -> dict:
    """The design report; refuse a scenario that violates a check unless ``design.force``.

    ``resolved``: the scenario's parts when the caller has them (:func:`~mjbench.scenario.parts.resolve`)."""
    resolved = resolved or resolve(scenario)
    report = design_report(resolved.graph, resolved.plant, resolved.gains)
    violations = report.violations()
    if violations and not scenario.design.force:
        raise MjbenchInputError(
            f"scenario {scenario.name!r} fails its design checks: " + "; ".join(violations)
            + " (set design.force: true to run it anyway)"
        )
    return report.to_dict()


def make_dispatcher(scenario, plant, graph, agents, schedule) -> Dispatcher:
    """The controller implementation the scenario asks for (``controller.implementation``).

    ``agents``: set-up laws by agent name (:func:`mjbench.laws.make_laws`), or bare
    DistributedAdaptiveAgents (the thesis law). ``auto`` takes the compiled kernel when it
    implements these laws exactly (:func:`mjbench.fast.laws.kernel_agents`) and builds,
    else the Python dispatcher (saying why once on stderr when the compiler is missing).
    ``fast`` refuses a law the kernel does not implement: nothing runs silently as another law.
    The kernel runs the safety filter (``safety.filter``) too, except range-sensor noise
    (``noise_std_m > 0`` with a spacing constraint: numpy's generator), which ``fast`` refuses
    and ``auto`` gives to the Python dispatcher.
    """
    choice = scenario.controller.implementation
    if choice == "reference":
        return NetworkDispatcher(scenario, plant, graph, agents, schedule)
    if scenario.safety.filter.draws_range_noise:
        if choice == "fast":
            raise MjbenchInputError(
                "controller.implementation: fast: the compiled safety filter has no range-sensor noise "
                "(safety.filter.range_sensor.noise_std_m > 0); use implementation: auto or reference"
            )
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


NATIVE_PERIODS = 100  # watch periods per call of the kernel's loop (1 s of simulation at 10 ms): Ctrl-C waits at most that


def kernel_or_none():
    """The compiled kernel (the run monitor's quick look), or None without a C compiler (numpy then)."""
    try:
        from mjbench.fast.build import load_kernel

        return load_kernel()
    except ImportError:  # FastPathUnavailable: no C compiler
        return None


@dataclass(frozen=True)
class RunParts:
    """What a run of a scenario is made of, built once by :func:`prepare_run`.

    Attributes:
        design: the design-check report; plant: the compiled plant; dispatcher: the
        controller (reference or compiled); law, law_settings: the law's name and settings.
    """

    design: dict
    plant: object
    dispatcher: Dispatcher
    law: str
    law_settings: dict


def prepare_run(scenario, law=None) -> RunParts:
    """The design checks (refused unless ``design.force``), the plant, the laws (``law``: a
    registered name, a Law class or instance; default the scenario's ``controller.law``) and
    the dispatcher ``controller.implementation`` picks."""
    from mjbench.laws.api import law_label
    from mjbench.laws.build import make_laws

    resolved = resolve(scenario)  # the plain parts the platform and control layers take
    design = check_design(scenario, resolved)
    plant = build_plant(resolved.plant)
    graph = resolved.graph
    agents = make_laws(scenario, law, resolved=resolved)
    first = next(iter(agents.values()))
    schedule = AdaptationSchedule(scenario.adaptation.mode, scenario.adaptation.switch_time_s)
    dispatcher = make_dispatcher(scenario, plant, graph, agents, schedule)
    return RunParts(design, plant, dispatcher, law_label(first), first.settings())


class RunCore:
    """One run on one ``MjData``, stepped in chunks between the watch's checks.

    Args:
        scenario: the run's scenario (timing, safety).
        parts: the plant, the dispatcher and the law's name (:func:`prepare_run`).
        data: the plant's MjData, at the initial state, the dispatcher started on it.
        sinks: written as the run goes (:class:`~mjbench.stepping.protocols.Sink`); with any,
            the record store is a full one (what the run log writes).
        safety: the safety settings the watch applies (default the scenario's).

    Attributes:
        steps: physics steps taken; n_steps: the steps of the whole ``duration``.
        store: the record store (:class:`~mjbench.stepping.protocols.RecordStore`).
        watch: the run's :class:`~mjbench.stepping.watch.RunWatch`.

    The watch checks after every ``safety.check_period_s`` of steps counted from t = 0 (not
    after a last partial chunk); fault events go to the sinks at those checks, as they are
    found, and the scheduled ``adaptation_on`` at :meth:`close`.
    """

    def __init__(self, scenario, parts: RunParts, data, *, sinks: Sequence[Sink] = (), safety=None):
        self.scenario = scenario
        self.parts = parts
        self.dispatcher = parts.dispatcher
        self.data = data
        self.model = parts.plant.model
        self.sinks = tuple(sinks)
        self.n_steps = int(round(scenario.duration / scenario.physics.timestep_s))
        n_ticks = self.n_steps // scenario.control_substeps
        self.store = self.dispatcher.record_store(n_ticks, scenario.record_every, data, full=bool(self.sinks))
        self.watch = RunWatch(scenario, parts.plant, self.dispatcher.names, kernel=kernel_or_none(),
                              law_name=parts.law, safety=safety)
        self.check_every = max(1, int(round(scenario.safety.check_period_s / scenario.physics.timestep_s)))
        self.steps = 0
        self._faults_forwarded = 0
        self._filter_forwarded = 0
        self.context = RunContext(scenario, parts.plant, self.dispatcher.names, parts.design, scenario.record_every,
                                  tuple(self.dispatcher.agents), parts.law, parts.law_settings)

    def start(self) -> None:
        """Tell the sinks the run starts."""
        for sink in self.sinks:
            sink.start(self.context)

    @property
    def time_s(self) -> float:
        return round(float(self.data.time), 9)

    def advance(self, n: int, *, interrupted: Sequence = (), on_chunk: Callable[[int], None] | None = None) -> list[Event]:
        """Take ``n`` physics steps (fewer if the stop rule ends the run); return the new events.

        ``interrupted``: a sequence that becomes non-empty when a signal arrives (checked
        after every chunk; raises KeyboardInterrupt). ``on_chunk(steps)`` after each chunk
        that did not stop the run (a progress bar)."""
        found: list[Event] = []
        model, data, dispatcher = self.model, self.data, self.dispatcher
        while n > 0 and not self.watch.stop_reason:
            taken, look = 0, False
            if n >= self.check_every and self.steps % self.check_every == 0:
                taken, look = self._native_periods(n // self.check_every)
            if not taken:  # one chunk up to the next check, from Python
                taken = min(n, self.check_every - self.steps % self.check_every)
                mujoco.mj_step(model, data, taken)  # the controller ticks inside, keyed on sim time
                look = (self.steps + taken) % self.check_every == 0
            self.steps += taken
            n -= taken
            for sink in self.sinks:
                sink.advance(self.store)
            if interrupted or dispatcher.interrupted:
                raise KeyboardInterrupt  # Ctrl-C / SIGTERM arrived during the chunk
            if look:
                found += self._check()
                if self.watch.stop_reason:
                    break
            if on_chunk is not None:
                on_chunk(taken)
        return found

    def _native_periods(self, periods: int) -> tuple[int, bool]:
        """Up to ``periods`` watch periods (at most NATIVE_PERIODS) in the kernel's loop
        (``mjb_step_watched``, without the GIL), which stops after the first period the watch
        must look at. Returns (steps taken, whether to look); (0, False) where the loop cannot
        be used (no kernel, a Python controller, something in progress the watch follows)."""
        watch = self.dispatcher.native_watch(self._faults_forwarded, self._filter_forwarded)
        if watch is None:
            return 0, False
        scan = self.watch.monitor.native_scan(self.data)
        if scan is None:
            return 0, False
        (hinge, nhinge, limit, actuator, nact, threshold), warnings_seen = scan
        lib = self.watch.monitor.kernel
        why = ctypes.c_int(0)
        error = ctypes.create_string_buffer(512)
        done = lib.mjb_step_watched(self.model._address, self.data._address, self.check_every,
                                    min(periods, NATIVE_PERIODS), hinge, nhinge, limit, actuator, nact, threshold,
                                    warnings_seen, watch.commanded, watch.n, watch.tick, watch.stop_tick,
                                    watch.ring_written or None, watch.ring_seen, ctypes.byref(why), error, len(error))
        if done < 0:
            raise mujoco.FatalError(error.value.decode("utf-8", "replace"))
        return done * self.check_every, bool(why.value)

    def _check(self) -> list[Event]:
        new = self.watch.check(self.time_s, self.data, self.dispatcher)
        faults = self.dispatcher.faults
        if faults is not None and len(faults.events) > self._faults_forwarded:
            fresh = fault_events(faults)[self._faults_forwarded:]
            self._faults_forwarded += len(fresh)
            self._tell(fresh)
        chosen = self.dispatcher.safety_filter
        acted: list[Event] = []
        if chosen is not None and len(chosen.events) > self._filter_forwarded:
            acted = list(chosen.events[self._filter_forwarded:])
            self._filter_forwarded = len(chosen.events)
            self._tell(acted)
        self._tell(new)
        return acted + new  # the filter's safety_filter_active events are new events of the run too

    def _tell(self, events: list[Event]) -> None:
        for sink in self.sinks:
            for event in events:
                sink.event(event)

    def series(self) -> TimeSeries:
        """The recorded signals so far."""
        series = self.store.series()
        if series.law != self.parts.law:  # the compiled log does not know the law's name
            series = dataclasses.replace(series, law=self.parts.law)
        return series

    def summary(self, status: RunStatus) -> tuple[TimeSeries, dict, tuple[Event, ...], list[Event]]:
        """(series, metrics object, events in time order, the scheduled events) of the run so far."""
        from mjbench.stepping.watch import scheduled_events

        series = self.series()
        reached = float(self.data.time)
        scheduled = scheduled_events(self.scenario, series, reached)
        chosen = self.dispatcher.safety_filter
        found = fault_events(self.dispatcher.faults) + (list(chosen.events) if chosen is not None else [])
        metrics, events = self.watch.summary(series, status, reached, found, scheduled=scheduled)
        if chosen is not None:
            metrics["safety_filter"] = chosen.report()
        return series, metrics, events, scheduled

    def close(self, status: RunStatus, scheduled: Sequence[Event] = ()) -> None:
        """Give the sinks the scheduled events, then finish them (however the run ended)."""
        try:
            self._tell(list(scheduled))
        finally:
            for sink in self.sinks:
                sink.finish(status)


@contextlib.contextmanager
def deferred_interrupts():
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
