"""One run's watch: the run monitor, the events it finds, the stop rule, and the summary.

The single run (:class:`mjbench.stepping.core.RunCore`), the Monte Carlo batch (one watch per
row, :meth:`mjbench.batch.MonteCarlo.run_monitored`) and the learning environments use the
same watch, so a run gives the same events, end and metrics object whichever loop stepped it.

Each event has one detector:

* the run monitor (:class:`mjbench.adverse.monitors.RunMonitor`, every ``safety.check_period_s``):
  pendulum limit, contacts, saturation, non-finite state, MuJoCo warnings; and a non-finite
  command of a law (:func:`nonfinite_commands`);
* the fault injector (the reference one or the kernel's tables): fault starts and ends;
* the schedule: ``adaptation_on`` at ``adaptation.switch_time_s`` (:func:`scheduled_events`).

The run log writes the events it is given; it detects none itself.
"""

from __future__ import annotations

import math

import numpy as np

from mjbench.adverse.monitors import Event, RunMonitor
from mjbench.sim.metrics import TimeSeries, compute_metrics
from mjbench.stepping.status import RunStatus


def stop_reason_of(events: list[Event], safety) -> str:
    """The reason to stop now, or "" (a non-finite state or command always stops; a failure
    kind of ``safety.failures`` stops when ``safety.on_failure`` is ``stop``)."""
    for event in events:
        if event.kind == "nonfinite":
            return event.detail if event.agent else f"non-finite plant state at t = {event.time_s:.3f} s"
        if safety.on_failure == "stop" and event.kind in safety.failures:
            return f"{event.kind} {event.agent} at t = {event.time_s:.3f} s ({event.detail})".replace("  ", " ")
    return ""


def nonfinite_commands(dispatcher, law_name: str) -> list[Event]:
    """A ``nonfinite`` event naming the law and agent whose latest voltage is NaN or inf (MuJoCo
    would zero it with a warning; the run stops on it like on a non-finite state)."""
    commanded = dispatcher.commanded_voltages()
    if commanded is None or math.isfinite(sum(commanded)):  # a NaN or inf makes the sum non-finite
        return []
    k = int(np.flatnonzero(~np.isfinite(commanded))[0])
    t = float(dispatcher.latest.time_s)
    return [Event(round(t, 9), "nonfinite", dispatcher.names[k],
                  f"law {law_name!r} returned voltage {commanded[k]} for agent {dispatcher.names[k]!r} at t = {t:.3f} s")]


def fault_events(faults) -> list[Event]:
    """The fault events a dispatcher's fault log holds (as :class:`Event`)."""
    if faults is None:
        return []
    return [Event(e.time_s, e.kind, e.target, e.fault) for e in faults.events]


def scheduled_events(scenario, series: TimeSeries, reached_s: float) -> list[Event]:
    """``adaptation_on`` at the switch time (``adaptation.mode: switch``) if the run passed it
    before ``reached_s`` [s] and its law adapts (some recorded row has adaptation on)."""
    adapts = series.adaptation_on.any() if len(series.adaptation_on) else True  # not for a law without adaptation
    if scenario.adaptation.mode == "switch" and scenario.adaptation.switch_time_s < reached_s and adapts:
        return [Event(scenario.adaptation.switch_time_s, "adaptation_on", "", "adaptive augmentation switched on")]
    return []


def summarize_run(scenario, series: TimeSeries, events: list[Event], status: RunStatus,
                  reached_s: float, *, scheduled: list[Event] | None = None) -> tuple[dict, tuple[Event, ...]]:
    """The metrics object of a finished run (with its ``events`` and ``ended``) and its events
    in time order: ``events`` (the monitor's, then the faults') plus ``scheduled`` (default
    :func:`scheduled_events`). A run that did not complete is measured over what was simulated."""
    events = list(events) + (scheduled_events(scenario, series, reached_s) if scheduled is None else list(scheduled))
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


class RunWatch:
    """The monitor of one run, the events it found and the stop rule.

    Args:
        scenario: the run's scenario (its ``safety`` and the voltage limit).
        plant: the compiled plant; names: the agents in order.
        kernel: the compiled kernel for the monitor's quick look, or None (numpy).
        law_name: the law, named in a non-finite command's event.
        safety: the safety settings to apply (default the scenario's; the learning
            environments pass theirs with their own ``on_failure``).

    Attributes:
        events: the monitor's events so far, in the order found.
        stop_reason: why the run must stop ("" while it may go on).
    """

    def __init__(self, scenario, plant, names, *, kernel=None, law_name: str = "", safety=None):
        self.scenario = scenario
        self.safety = scenario.safety if safety is None else safety
        self.monitor = RunMonitor(plant, names, self.safety, scenario.platform.motor.voltage_limit_v, kernel=kernel)
        self.law_name = law_name
        self.events: list[Event] = []
        self.stop_reason = ""

    def check(self, t: float, data, dispatcher=None) -> list[Event]:
        """The new events at simulation time ``t`` [s] (the monitor's on ``data``; with a
        ``dispatcher``, a non-finite command too); sets :attr:`stop_reason` by the stop rule."""
        new = self.monitor.check(t, data)
        if dispatcher is not None:
            new += nonfinite_commands(dispatcher, self.law_name)
        return self.add(new)

    def add(self, new: list[Event]) -> list[Event]:
        """Add events found elsewhere (the batch's look at a row); apply the stop rule to them."""
        if new:
            self.events.extend(new)
            if not self.stop_reason:
                self.stop_reason = stop_reason_of(new, self.safety)
        return new

    def status(self, reached_s: float) -> RunStatus:
        """``stopped`` (the stop rule ended it) or ``completed`` at ``reached_s`` [s]."""
        if self.stop_reason:
            return RunStatus("stopped", round(reached_s, 9), self.stop_reason)
        return RunStatus("completed", round(reached_s, 9))

    def summary(self, series: TimeSeries, status: RunStatus, reached_s: float, faults: list[Event],
                *, scheduled: list[Event] | None = None) -> tuple[dict, tuple[Event, ...]]:
        """The metrics object and events of the run (:func:`summarize_run`)."""
        return summarize_run(self.scenario, series, self.events + list(faults), status, reached_s, scheduled=scheduled)
