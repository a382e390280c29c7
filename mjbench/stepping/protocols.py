"""The typed contracts of a run's collaborators (checked statically; nothing probes for them).

A run (:class:`mjbench.stepping.core.RunCore`) is handed a dispatcher, asks it for a record
store, and feeds the sinks. Each is a ``typing.Protocol``: any object with these members
works, and ``tests/test_stepping_core.py`` checks that the built-in implementations have
every member (``runtime_checkable`` ``isinstance``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol, Sequence, runtime_checkable

if TYPE_CHECKING:
    from mjbench.adverse.monitors import Event
    from mjbench.sim.dispatcher import NativeWatch
    from mjbench.sim.metrics import TimeSeries
    from mjbench.sim.recorder import RecordBlock
    from mjbench.stepping.status import RunContext, RunStatus


@runtime_checkable
class FaultEvent(Protocol):
    """One fault starting or ending (:class:`mjbench.adverse.faults.FaultEvent`)."""

    time_s: float
    kind: str
    target: str
    fault: str


@runtime_checkable
class FaultLog(Protocol):
    """The fault events a dispatcher has passed so far, in time order."""

    @property
    def events(self) -> Sequence[FaultEvent]: ...


@runtime_checkable
class RecordStore(Protocol):
    """The rows recorded so far: one per ``record_every`` control ticks.

    ``block`` is only asked of a *full* store (``Dispatcher.record_store(..., full=True)``,
    made when the run has sinks): it holds what the run log writes."""

    @property
    def count(self) -> int: ...

    def series(self) -> TimeSeries: ...

    def block(self, start: int, stop: int) -> RecordBlock: ...


@runtime_checkable
class SafetyFilter(Protocol):
    """What a run reads of its safety filter (:class:`mjbench.safety.CbfSafetyFilter`): the
    ``safety_filter_active`` events so far (one per episode of action, in the order found) and
    the report of what it did (metrics.json's ``safety_filter``)."""

    events: Sequence[Event]

    def report(self) -> dict: ...


@runtime_checkable
class Dispatcher(Protocol):
    """The controller of every agent, called as ``mjcb_control`` (``__call__(model, data)``).

    Attributes:
        names: the agents in order.
        agents: one object per agent with the law's ``fields`` and ``log()`` (the recorder,
            the sinks read them).
        faults: the fault events so far, or None without faults.
        interrupted: set when a Ctrl-C reached a hook the C callback called (the run stops
            at the next chunk).
        safety_filter: the safety filter between the laws and the actuators
            (:class:`SafetyFilter`), or None without one.
    """

    names: tuple[str, ...]
    agents: Sequence
    faults: FaultLog | None
    interrupted: bool
    safety_filter: "SafetyFilter | None"

    def __call__(self, model, data) -> None: ...

    def start(self, data) -> None: ...

    def commanded_voltages(self) -> Sequence[float] | None: ...

    def record_store(self, n_ticks: int, every: int, data, *, full: bool) -> RecordStore: ...

    def native_watch(self, faults_forwarded: int, filter_forwarded: int) -> "NativeWatch | None":
        """What the kernel's stepping loop (:class:`mjbench.sim.dispatcher.NativeWatch`) watches of this dispatcher, or
        None where its control callback runs Python (the run then steps one watch period at a time)."""
        ...


@runtime_checkable
class Sink(Protocol):
    """Something written as the run goes (the MCAP log): ``start`` once, ``advance`` after every
    chunk of steps (encode the store's new rows), ``event`` for each event as it is found,
    ``finish`` however the run ends (Ctrl-C, a signal, an exception included)."""

    def start(self, context: RunContext) -> None: ...

    def advance(self, store: RecordStore) -> None: ...

    def event(self, event: Event) -> None: ...

    def finish(self, status: RunStatus) -> None: ...
