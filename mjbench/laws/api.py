"""The law API: what a distributed control law is given, what it returns, what it logs.

A *law* is a Python class. mjbench builds one instance per agent, per run, and calls it once
per control period. The contract:

1. ``__init__(self, **settings)``: the law's own settings only (gains, leak rates, ...), as
   given in the scenario (``controller.law_settings``), on the command line
   (``--arms NAME:key=value``) or by a script. No plant, no agent, no network yet.
2. ``setup(self, context: AgentContext)``: once per agent, on a fresh copy of the configured
   instance. ``context`` is everything the agent may know before the run: its own design
   model A_i, B_i, C_i (never the true plant), its gains, its in-neighbours and their weights
   a_ij, whether it hears the leader (k_i), the control period and the voltage limit.
3. ``initial_message(self) -> float``: what the agent broadcasts before its first step
   (default 0.0).
4. ``step(self, inputs: Inputs) -> Command`` every control period T: ``inputs`` holds the
   time, the agent's own sensor readings (quantized encoders and filtered velocities, after
   sensor faults) and the latest messages of its in-neighbours (after link faults), and the
   leader's output if it hears the leader. It returns the voltage to apply over the period
   (before actuator faults and the +/-10 V limit), the message to broadcast (received by the
   out-neighbours at the next period) and, optionally, the reference it tracks (m; used for
   RMS(y - y_r) and the figures).
5. ``log(self) -> dict``: the values of the fields it declares in :attr:`Law.fields` (names
   and units), read at every record instant after ``step``. They go to the MCAP log,
   timeseries.npz and the figures.
6. ``get_state()`` / ``set_state(state)``: a copy of the law's internal state and its
   restoration (default: a deep copy of the instance's attributes), so that a rewind of the
   plant rewinds the controller too.

A law never sees another agent's state, MuJoCo's model or data, or the true plant: the
dispatcher hands it only ``context`` and ``inputs``. A law whose :attr:`Law.information` is
``"global"`` (the centralized baseline) is the one exception, labelled as such everywhere:
its ``inputs.all_measurements`` holds every agent's readings and it always hears the leader.

Messages are scalars (m), like the thesis' y_rj: the link faults (delay, loss, cut, false
reference) act on them.

**A vectorized law** (docs/laws.md, "Writing a fast law") sets the class attribute
``vectorized = True`` and serves many runs at once: mjbench steps R runs in lockstep
(:mod:`mjbench.batch.lockstep`: suites, sweeps, tuning) and calls one instance per agent once
per control period for all of them, with arrays whose leading axis is the run:

* ``setup(context)`` as above (the R runs of a group give the agent the same context);
* ``step(inputs)``: ``inputs.time_s`` a float (the runs share their clock),
  ``inputs.measurement`` (R, n) (read-only), ``inputs.neighbour_messages`` (R, n_in) (columns in
  ``context.in_neighbours`` order), ``inputs.leader_message`` (R,) or None; it returns
  ``Command(voltage (R,), message (R,), reference (R,) or None)`` (a scalar broadcasts);
* its state attributes start as scalars in ``setup`` and become (R,) arrays by broadcasting
  the first time ``step`` assigns them (``self.z = self.z + T * (y - r)``); ``log()`` returns
  per field an (R,) (or (R, k)) array, or a scalar that broadcasts;
* ``initial_message()`` a float, the same for every run.

**The row rule**: row r of every output may depend only on row r of the inputs (and the
law's own row-r state): elementwise numpy (``+ - * /``, ``np.where``, ``np.clip``, ``np.tanh``)
and sums over the last axis (``np.sum(w * m, axis=-1)``) keep it, and give the same bits for
any R. ``@``, ``np.dot``, ``np.einsum`` and ``np.linalg`` on the stacked arrays call BLAS,
whose rounding may depend on R: they break the equality with the run alone (tested); write a
small product as a sum over the last axis instead. Run alone (``mjbench run``, compare, the
logs), a vectorized law is called with R = 1 (:mod:`mjbench.laws.vectorized`), so it is the
same law with the same arithmetic on every path.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field
from typing import ClassVar, NamedTuple

import numpy as np

from mjbench.errors import MjbenchInputError


class LawError(MjbenchInputError):
    """A law that cannot be found, built or called: names the law and the agent."""


@dataclass(frozen=True)
class LogField:
    """One signal a law logs.

    Attributes:
        name: key in :meth:`Law.log` and in the log's ``/run`` messages (``agents.NAME``).
        unit: SI unit ("m", "V", "m s", "-", ...).
        description: one line.
        size: 1 for a scalar, k for a vector of k numbers; ``"n"`` means the agent's number of
            states, ``"n+1"`` the states plus one, ``"N"`` the number of agents.
    """

    name: str
    unit: str
    description: str = ""
    size: int | str = 1

    def resolved_size(self, n_states: int, n_agents: int = 1) -> int:
        if self.size == "n":
            return n_states
        if self.size == "n+1":
            return n_states + 1
        if self.size == "N":
            return n_agents
        return int(self.size)


@dataclass(frozen=True)
class AdaptationSchedule:
    """When the adaptive augmentation is on: never, always, or from ``switch_time_s`` on."""

    mode: str
    switch_time_s: float = 0.0

    def is_on(self, t: float) -> bool:
        if self.mode == "off":
            return False
        if self.mode == "on":
            return True
        return t >= self.switch_time_s - 1e-12


@dataclass(frozen=True)
class AgentContext:
    """What one agent may know before the run (all SI units).

    Attributes:
        name: the agent's name.
        index: its position in the network's agent order.
        A: (n, n), B: (n, 1), C: (1, n): its nominal design model (eq. 2.21-2.24), input in V,
            output the cart position in m.
        state_names: the n states, e.g. ("x", "theta", "xdot", "thetadot").
        K1: (1, n) and K2: (1, 1): the scenario's nominal gains (Table 2.4 or LQR).
        Gamma_W: (n+1, n+1) adaptive gain; w_max, projection_epsilon: the projection's bounds.
        lyapunov_q_scale: q of Q = q I in A_f^T P + P A_f = -Q.
        in_neighbours: names of the agents it receives messages from, in ``inputs`` order.
        in_weights: a_ij of those links.
        hears_leader: k_i = 1.
        period_s: control period T (s).
        voltage_limit_v: the DAC limit (V); the dispatcher clips, a law may use it.
        force_per_volt_n: b_u, the motor force per volt at stall (N/V) of the nominal model.
        adaptation: the scenario's adaptation schedule (``is_on(t)``).
        all_agents: only for laws with ``information = "global"``: every agent's name, in
            order, their models as a tuple of (A, B, C) and their state names; empty otherwise.
    """

    name: str
    index: int
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    state_names: tuple[str, ...]
    K1: np.ndarray
    K2: np.ndarray
    Gamma_W: np.ndarray
    w_max: float
    projection_epsilon: float
    lyapunov_q_scale: float
    in_neighbours: tuple[str, ...]
    in_weights: tuple[float, ...]
    hears_leader: bool
    period_s: float
    voltage_limit_v: float
    force_per_volt_n: float
    adaptation: object
    all_agents: tuple[str, ...] = ()
    all_models: tuple = ()
    all_state_names: tuple = ()

    @property
    def n_states(self) -> int:
        return int(self.A.shape[0])

    @property
    def leader_gain(self) -> int:
        """k_i in {0, 1}."""
        return 1 if self.hears_leader else 0


class Inputs(NamedTuple):
    """What one agent is given at one control period (an immutable tuple).

    Attributes:
        time_s: t = k T (s).
        measurement: (n,) its own readings in the design model's state order (read-only array).
        neighbour_messages: the latest message of each in-neighbour (context.in_neighbours order).
        leader_message: y0 (m) if it hears the leader, else None.
        all_measurements: only for ``information = "global"`` laws: every agent's readings.

    A vectorized law (:attr:`Law.vectorized`) gets ``measurement`` (R, n),
    ``neighbour_messages`` an (R, n_in) array and ``leader_message`` (R,) or None, for its R runs.
    """

    time_s: float
    measurement: np.ndarray
    neighbour_messages: tuple
    leader_message: float | None
    all_measurements: tuple | None = None


class Command(NamedTuple):
    """What a law returns each period: the voltage (V), the message it broadcasts (m), and
    optionally the reference output it tracks (m); for a vectorized law each an (R,) array
    (or a scalar, the same for every run)."""

    voltage_v: float
    message: float
    reference_m: float | None = None


@dataclass(frozen=True)
class Tunable:
    """One setting of a law that ``mjbench tune`` may search (docs/laws.md, "Tuning").

    Attributes:
        name: the keyword of the law's ``__init__`` it sets (its default there is the untuned value).
        low, high: the closed search range, in the setting's own unit (low < high).
        log: search on a log scale (both bounds > 0).
        integer: an integer setting (the search draws whole numbers).
        description: one line with the unit, for ``mjbench laws --tunables``.
    """

    name: str
    low: float
    high: float
    log: bool = False
    integer: bool = False
    description: str = ""

    def __post_init__(self) -> None:
        if not self.name.isidentifier():
            raise ValueError(f"Tunable name {self.name!r} is not an identifier (the keyword of the law's __init__)")
        if not (math.isfinite(self.low) and math.isfinite(self.high) and self.low < self.high):
            raise ValueError(f"Tunable {self.name!r}: needs finite low < high, got [{self.low}, {self.high}]")
        if self.log and self.low <= 0.0:
            raise ValueError(f"Tunable {self.name!r}: a log scale needs low > 0, got {self.low}")
        if self.integer and (self.low != int(self.low) or self.high != int(self.high)):
            raise ValueError(f"Tunable {self.name!r}: an integer setting needs whole bounds, got [{self.low}, {self.high}]")

    def contains(self, value) -> bool:
        """Whether ``value`` is a number inside [low, high] (and whole for an integer setting)."""
        try:
            number = float(value)
        except (TypeError, ValueError):
            return False
        if isinstance(value, bool) or not math.isfinite(number):
            return False
        if self.integer and number != int(number):
            return False
        return self.low <= number <= self.high

    def describe(self) -> str:
        scale = "log" if self.log else "linear"
        kind = "int" if self.integer else "float"
        return f"{self.name} in [{self.low:g}, {self.high:g}] ({scale}, {kind})" + (f": {self.description}" if self.description else "")


class Law:
    """Base class of a control law (the contract is in the module docstring).

    Class attributes a law sets:
        name: the registry name (``controller.law: NAME``).
        summary: one line for ``mjbench laws``.
        fields: the :class:`LogField` s that :meth:`log` returns.
        information: ``"local"`` (distributed: own readings and in-neighbours' messages) or
            ``"global"`` (centralized: every agent's readings; breaks the distributed rule).
        tunables: the :class:`Tunable` settings ``mjbench tune`` may search (empty: the law
            cannot be tuned); each names a keyword of ``__init__`` whose default lies in its range.
        vectorized: ``step`` takes and returns arrays with a leading run axis (the module
            docstring): suites, sweeps and tuning then step its runs in lockstep.
    """

    name: ClassVar[str] = ""
    summary: ClassVar[str] = ""
    fields: ClassVar[tuple[LogField, ...]] = ()
    information: ClassVar[str] = "local"
    tunables: ClassVar[tuple[Tunable, ...]] = ()
    vectorized: ClassVar[bool] = False

    context: AgentContext

    def setup(self, context: AgentContext) -> None:
        """Called once per agent before the run; the default keeps ``context``."""
        self.context = context

    def initial_message(self) -> float:
        return 0.0

    def step(self, inputs: Inputs) -> Command:
        raise NotImplementedError(f"law {type(self).__name__} does not implement step(inputs)")

    def log(self) -> dict:
        return {}

    def get_state(self):
        return copy.deepcopy(self.__dict__)

    def set_state(self, state) -> None:
        self.__dict__.clear()
        self.__dict__.update(copy.deepcopy(state))

    def settings(self) -> dict:
        """The settings this instance was configured with (for the run's record)."""
        return dict(getattr(self, "_settings", {}))


def law_label(law_or_class) -> str:
    """The law's registry name, or its class name."""
    cls = law_or_class if isinstance(law_or_class, type) else type(law_or_class)
    return getattr(cls, "name", "") or cls.__name__


def check_command(command, law_name: str, agent: str, time_s: float) -> Command:
    """The law's return value as a Command of finite-typed floats, or a LawError naming both.

    A NaN or infinite voltage is passed on (the run monitor reports the non-finite state it
    causes); a wrong type or shape is an error at once."""
    if type(command) is Command and type(command[0]) is float and type(command[1]) is float:
        return command
    try:
        if isinstance(command, Command):
            voltage, message, reference = command
        else:
            items = tuple(command)
            if len(items) not in (2, 3):
                raise ValueError(f"{len(items)} values")
            voltage, message = items[0], items[1]
            reference = items[2] if len(items) == 3 else None
        voltage = float(np.asarray(voltage, dtype=float).reshape(()))
        message = float(np.asarray(message, dtype=float).reshape(()))
        reference = None if reference is None else float(np.asarray(reference, dtype=float).reshape(()))
    except (TypeError, ValueError) as error:
        raise LawError(
            f"law {law_name!r}, agent {agent!r}, t = {time_s:.3f} s: step() must return Command(voltage_v, message"
            f"[, reference_m]) of scalars, got {type(command).__name__} ({error})"
        ) from None
    return Command(voltage, message, reference)


def nan_if_none(value: float | None) -> float:
    return math.nan if value is None else value


__all__ = ["AgentContext", "Command", "Inputs", "Law", "LawError", "LogField", "Tunable", "check_command", "law_label"]
