"""What a sink is told when a run starts and ends, and the exception of an interrupted run."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class RunContext:
    """What a sink (a log writer, a live view) is told when a run starts.

    Attributes:
        scenario: the scenario as run; plant: the compiled plant; names: the agents in order;
        design: the design-check report; record_every: control ticks per record;
        laws: one object per agent (its ``fields``, ``context``); law, law_settings: its name
        and settings as logged.
    """

    scenario: object
    plant: object
    names: tuple[str, ...]
    design: dict
    record_every: int
    laws: tuple = ()
    law: str = "thesis"
    law_settings: dict = field(default_factory=dict)


@dataclass(frozen=True)
class RunStatus:
    """How a run ended: ``completed``, ``stopped`` (the stop rule), ``interrupted`` (Ctrl-C, a
    signal) or ``failed`` (an exception); ``time_s`` the simulation time reached (s)."""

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
