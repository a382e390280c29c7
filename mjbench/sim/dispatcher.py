"""One control callback for all agents: sensors -> messages -> each agent's law -> voltages.

Installed as ``mjcb_control`` (see :mod:`mjbench.sim.callbacks`). MuJoCo calls it on every
``mj_forward``; it acts once per control tick, keyed on simulation time, and otherwise leaves
``data.ctrl`` (the held voltages) alone. At tick k (t = k T):

1. every agent's sensors are read (quantized encoders, filtered velocities), after the
   sensor faults;
2. the messages every agent broadcast at tick k - 1 (its law's ``initial_message()`` at
   k = 0) and the leader's y0 are delivered through the link faults: agent i is handed only
   its in-neighbours' messages, and y0 only if it is leader-connected (k_i = 1); a law with
   ``information = "global"`` (labelled centralized) also gets every agent's readings;
3. each law's ``step(inputs)`` returns its voltage (Table 2.1: u = -K1 x - K2 z - What^T
   sigma(x), eq. 2.17) and its next message; its own states move to t + T inside ``step``;
4. the safety filter (``safety.filter``, :mod:`mjbench.safety`), the actuator faults, the
   +/-10 V DAC clip, and the voltages are written to the motors and held until the next
   tick; the leader advances to t + T.

The laws are :class:`mjbench.laws.Law` objects (:mod:`mjbench.laws.api` has the contract).
An exception inside a law, or a return value of the wrong type, becomes a
:class:`~mjbench.laws.api.LawError` naming the law, the agent and the time; the runner
closes its sinks (the log stays readable) and the CLI exits with code 2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import partial

import numpy as np

from mjbench.control.agent_law import DistributedAdaptiveAgent
from mjbench.control.graph import CommunicationGraph
from mjbench.control.ordered import norm
from mjbench.laws.api import AdaptationSchedule, Command, Inputs, LawError, check_command, law_label  # noqa: F401 (AdaptationSchedule: also imported from here)
from mjbench.platform.builder import Plant
from mjbench.platform.sensors import CartSensors, picker
from mjbench.scenario.parts import filter_parts, plant_parts, sensor_parts
from mjbench.scenario.schema import Scenario
from mjbench.sim.leader import Leader


@dataclass
class TickRecord:
    """What the dispatcher saw and did at its latest tick (for recorders and tests)."""

    time_s: float = 0.0
    measurements: tuple = ()
    reference_outputs: np.ndarray | None = None
    leader_output_m: float = 0.0
    command_m: float = 0.0
    voltages_v: np.ndarray | None = None
    adaptation_on: bool = False
    commanded_voltages_v: np.ndarray | None = None
    messages: np.ndarray | None = None
    filtered_voltages_v: np.ndarray | None = None  # after the safety filter (None without one)


@dataclass(frozen=True)
class NativeWatch:
    """The dispatcher's part of ``mjb_step_watched`` (kernel.c): addresses of doubles in its
    controller state and the thresholds after which the Python watch must look.

    Attributes:
        tick: address of the latest tick's number.
        stop_tick: the tick at which the next fault event is due (-1: none).
        commanded: address of the N voltages the laws asked for at the latest tick; n: N.
        ring_written: address of the safety filter's episode counter (0: no filter).
        ring_seen: the episodes already handed to the run.
    """

    tick: int
    stop_tick: float
    commanded: int
    n: int
    ring_written: int = 0
    ring_seen: float = 0.0


class NetworkDispatcher:
    """The ``mjcb_control`` callback driving every agent of the network.

    Args:
        scenario: the scenario (timing, sensors, leader, voltage limit).
        plant: the compiled plant (indices of every cart).
        graph: the communication graph (in-neighbours, weights, leader gains).
        agents: one set-up law per agent name (:func:`mjbench.laws.make_laws`); a bare
            :class:`~mjbench.control.agent_law.DistributedAdaptiveAgent` is wrapped as the
            thesis law with ``adaptation`` as its schedule.
        adaptation: when the adaptive part of a wrapped thesis agent is on.
        faults: the scenario's faults, or None (see :mod:`mjbench.adverse.faults`).
    """

    def __init__(
        self,
        scenario: Scenario,
        plant: Plant,
        graph: CommunicationGraph,
        agents: dict,
        adaptation: AdaptationSchedule,
        faults=None,
    ):
        self.plant = plant
        self.graph = graph
        self.names = tuple(graph.names)
        self.adaptation = adaptation
        self.laws = [_as_law(agents[name], graph, name, scenario.control.period_s, adaptation) for name in self.names]
        self.agents = self.laws  # the name the recorder, sinks and tests use
        self.law_name = law_label(self.laws[0]) if self.laws else ""
        self.period_s = scenario.control.period_s
        self.voltage_limit_v = scenario.platform.motor.voltage_limit_v
        self.actuators = np.array([plant.cart(name).actuator for name in self.names])
        cart_order = [plant.cart(name) for name in self.names]
        self.sensors = CartSensors(cart_order, sensor_parts(scenario.sensors), self.period_s)
        self.leader = Leader(scenario.leader, self.period_s)
        self.safety_filter = safety_filter(scenario, cart_order, self.period_s)
        self.filtered_voltages = [0.0] * len(self.names)  # the latest tick's voltages after the filter (V)
        self.faults = faults
        if faults is None and scenario.faults:
            from mjbench.adverse.faults import FaultInjector

            self.faults = FaultInjector(
                scenario.faults, self.names, self.sensors.channel_index(self.names), self.period_s, scenario.seed
            )
        index = {name: k for k, name in enumerate(self.names)}
        self.in_neighbours = [tuple(index[j] for j in graph.in_neighbours(name)) for name in self.names]
        self.in_weights = [tuple(graph.in_weights(name)) for name in self.names]
        self.global_view = [getattr(law, "information", "local") == "global" for law in self.laws]
        self.leader_gains = [1 if g else graph.leader_gain(name) for name, g in zip(self.names, self.global_view)]
        self.last_tick = -1
        self.latest = TickRecord()
        self.on_tick = None  # optional hook(dispatcher) after each tick (recording)
        self.messages = [float(law.initial_message()) for law in self.laws]
        # what each tick needs per agent, looked up once: (index, law, label, name, picker of its
        # in-neighbours' messages, hears the leader, global view); the laws that report an
        # adaptation switch; MuJoCo's ctrl array (per MjData: making the view costs a few us)
        self._plan = tuple(
            (k, law, law_label(law), name, picker(self.in_neighbours[k]), bool(self.leader_gains[k]), self.global_view[k])
            for k, (law, name) in enumerate(zip(self.laws, self.names))
        )
        self._any_global = any(self.global_view)
        self._adaptive_laws = tuple(law for law in self.laws if hasattr(law, "adaptation_on"))
        self._ctrl = (None, None)
        self._actuator_indices = [int(i) for i in self.actuators]

    interrupted = False  # the Python callback raises KeyboardInterrupt itself (a flag only the compiled one needs)

    def record_store(self, n_ticks: int, every: int, data, *, full: bool):
        """The Python record store of this run (:class:`~mjbench.sim.recorder.Recorder`), kept
        every ``every`` ticks from ``data``, installed as this dispatcher's ``on_tick``;
        ``full``: also what the run log writes."""
        from mjbench.sim.recorder import Recorder

        recorder = Recorder(self.plant, self.names, n_ticks, every, data, full=full)
        self.on_tick = recorder
        return recorder

    def weight_norms(self) -> np.ndarray:
        """||What_i|| (Frobenius) of every agent whose law has adaptive weights, NaN otherwise, shape (N,)."""
        out = np.full(len(self.laws), np.nan)
        for k, law in enumerate(self.laws):
            W = getattr(law, "W_hat", None)
            if W is not None:
                out[k] = norm(W)
        return out

    @property
    def latest(self) -> TickRecord:
        """What the latest tick saw and did.

        Built on first access, from the values the tick kept: the recorder reads one tick in
        ``record_every``, and making its arrays costs more than the rest of a trivial law's tick.
        """
        if self._latest is None:
            t, measurements, references, y0, applied, adaptation_on, commanded, messages = self._latest_values
            rows = np.array((commanded, applied, references, messages))
            filtered = None if self.safety_filter is None else np.array(self.filtered_voltages, dtype=float)
            self._latest = TickRecord(t, measurements, rows[2], y0, self.leader.command(t), rows[1], adaptation_on,
                                      rows[0], rows[3], filtered)
        return self._latest

    def commanded_voltages(self):
        """The voltages the laws asked for at the latest tick (V, one per agent; None before the
        first), without building ``latest``: the runner checks them every monitor period."""
        if self._latest is not None:
            return self._latest.commanded_voltages_v
        return self._latest_values[6]

    def native_watch(self, faults_forwarded: int, filter_forwarded: int):
        """None: this controller is Python, called by MuJoCo at every tick (the run steps one
        watch period at a time; :meth:`mjbench.stepping.protocols.Dispatcher.native_watch`)."""
        return None

    @latest.setter
    def latest(self, record: TickRecord) -> None:
        self._latest = record

    def start(self, data) -> None:
        """Reset the sensors at the initial positions; call after the plant's reset, before stepping."""
        self.sensors.reset(data)
        if self.safety_filter is not None:
            self.safety_filter.reset(data)
        self.last_tick = -1

    # --- save and restore with the plant ---------------------------------------------

    def get_state(self) -> dict:
        """Everything the controller side holds (laws, sensors, leader, faults, messages), copied."""
        import copy

        return {
            "laws": [law.get_state() for law in self.laws],
            "sensors": copy.deepcopy(self.sensors.filter.__dict__),
            "leader": copy.deepcopy(self.leader.__dict__),
            "faults": copy.deepcopy(self.faults.__dict__) if self.faults is not None else None,
            "safety_filter": copy.deepcopy(self.safety_filter.__dict__) if self.safety_filter is not None else None,
            "messages": list(self.messages),
            "last_tick": self.last_tick,
            "latest": self.latest,
        }

    def set_state(self, state: dict) -> None:
        """Restore :meth:`get_state`; restore the plant with ``mj_setState`` alongside."""
        import copy

        for law, saved in zip(self.laws, state["laws"]):
            law.set_state(saved)
        self.sensors.filter.__dict__.update(copy.deepcopy(state["sensors"]))
        self.leader.__dict__.update(copy.deepcopy(state["leader"]))
        if self.faults is not None and state["faults"] is not None:
            self.faults.__dict__.update(copy.deepcopy(state["faults"]))
        if self.safety_filter is not None and state.get("safety_filter") is not None:
            self.safety_filter.__dict__.update(copy.deepcopy(state["safety_filter"]))
        self.messages = list(state["messages"])
        self.last_tick = state["last_tick"]
        self.latest = state["latest"]

    # --- the callback ----------------------------------------------------------------

    def __call__(self, model, data) -> None:
        tick = math.floor(data.time / self.period_s + 1e-6)  # the period that contains data.time (an int)
        if tick <= self.last_tick:
            return  # another mj_forward within the same control period: keep the held voltages
        self.last_tick = tick
        self.tick(data, tick * self.period_s)

    def _ctrl_view(self, data) -> memoryview:
        """``data.ctrl`` as a memoryview of MuJoCo's buffer (no numpy call per write), made once per MjData."""
        self._ctrl = (data, data.ctrl.data)
        return self._ctrl[1]

    def actuate(self, t: float, data, measurements, commanded: list[float]) -> list[float]:
        """Steps 4-5 of :meth:`tick` after the laws: the safety filter on the laws' voltages
        ``commanded`` (V; it reads ``measurements``, the readings after sensor faults), the
        actuator faults, the clip to the DAC range into ``data.ctrl``; returns the applied
        voltages (V) and keeps the filtered ones in ``filtered_voltages``."""
        filtered = commanded if self.safety_filter is None else self.safety_filter.apply(t, data, measurements, commanded)
        self.filtered_voltages = filtered
        faults = self.faults
        voltages = filtered if faults is None else faults.actuate(t, np.array(filtered)).tolist()
        limit = self.voltage_limit_v
        ctrl = self._ctrl[1] if self._ctrl[0] is data else self._ctrl_view(data)
        applied = []
        for i, u in zip(self._actuator_indices, voltages):
            u = -limit if u < -limit else limit if u > limit else u  # np.clip's result (a NaN passes)
            applied.append(u)
            ctrl[i] = u
        return applied

    def read_and_send(self, data, t: float):
        """Steps 1-2 of :meth:`tick` before the laws: the readings after sensor faults, the
        messages as sent after message faults, and y0. Returns (measurements, sent, y0)."""
        faults = self.faults
        y0 = self.leader.output_m
        if faults is None:
            return self.sensors.measure_readonly(data), self.messages, y0
        faults.begin_tick(t)
        measurements = self.sensors.measure_readonly(data, corrupt=partial(faults.corrupt_readings, t))
        return measurements, faults.sent_messages(t, self.messages, y0), y0

    def deliver(self, k: int, name: str, hears_leader: bool, t: float, sent, y0):
        """What agent ``k`` receives through the faulty links: (in-neighbours' messages, y0 or None)."""
        faults = self.faults
        neighbour_messages = tuple([faults.deliver(t, self.names[j], name, sent[j]) for j in self.in_neighbours[k]])
        return neighbour_messages, (faults.deliver(t, "leader", name, y0) if hears_leader else None)

    def tick(self, data, t: float) -> None:
        """One control period starting at ``t`` (see the module docstring).

        Written for a small per-tick cost (it runs every control period, in Python): the
        per-agent lookups are done once in ``__init__``, the scalars stay Python floats, and
        the tick makes one numpy array (the readings); the record's arrays are made when it is read.
        """
        faults = self.faults
        measurements, sent, y0 = self.read_and_send(data, t)
        everyone = measurements if self._any_global else None
        commanded, outgoing, references = [], [], []
        for k, law, label, name, pick_neighbours, hears_leader, global_view in self._plan:
            if faults is None:
                neighbour_messages = pick_neighbours(sent)
                leader_message = y0 if hears_leader else None
            else:
                neighbour_messages, leader_message = self.deliver(k, name, hears_leader, t, sent, y0)
            inputs = _new_tuple(Inputs, (t, measurements[k], neighbour_messages, leader_message,
                                         everyone if global_view else None))
            try:
                command = law.step(inputs)
            except LawError:
                raise
            except Exception as error:  # noqa: BLE001 - a law's bug, reported by name
                raise LawError(
                    f"law {label!r}, agent {name!r}, t = {t:.3f} s: step() raised {type(error).__name__}: {error}"
                ) from error
            if type(command) is not Command or type(command[0]) is not float or type(command[1]) is not float:
                command = check_command(command, label, name, t)  # (its own fast path, tested here inline)
            voltage, message, reference = command
            commanded.append(voltage)
            outgoing.append(message)
            references.append(math.nan if reference is None else reference)
        applied = self.actuate(t, data, measurements, commanded)
        adaptation_on = any(law.adaptation_on(t) for law in self._adaptive_laws) if self._adaptive_laws else False
        self._latest = None  # the TickRecord is built from these when it is read (see ``latest``)
        self._latest_values = (t, measurements, references, y0, applied, adaptation_on, commanded, tuple(self.messages))
        self.messages = outgoing
        self.leader.advance(t)
        if self.on_tick is not None:
            self.on_tick(self)


def safety_filter(scenario: Scenario, carts, period_s: float):
    """The scenario's safety filter (``safety.filter``) over ``carts`` (the plant's cart
    indices in agent order), or None for ``kind: none``."""
    chosen = filter_parts(scenario.safety.filter)
    if chosen is None:
        return None
    from mjbench.safety.cbf import CbfSafetyFilter

    return CbfSafetyFilter(chosen, plant_parts(scenario), carts, period_s, scenario.platform.motor.voltage_limit_v,
                           scenario.seed)


# _new_tuple(Inputs, fields) is Inputs(*fields) without the named tuple's Python-level __new__
_new_tuple = tuple.__new__


def _as_law(agent, graph: CommunicationGraph, name: str, period_s: float, adaptation: AdaptationSchedule):
    """A law object: a Law as it is, a vectorized law for one run (R = 1,
    :mod:`mjbench.laws.vectorized`), a bare DistributedAdaptiveAgent wrapped as the thesis law."""
    if getattr(type(agent), "vectorized", False):
        from mjbench.laws.vectorized import one_run

        return one_run(agent)
    if isinstance(agent, DistributedAdaptiveAgent):
        from mjbench.laws.thesis import ThesisLaw

        law = ThesisLaw(agent.reference_discretization)
        law.bind(_WrappedContext(graph, name, period_s, adaptation), agent)
        return law
    return agent


class _WrappedContext:
    """The little a wrapped DistributedAdaptiveAgent needs: period, schedule, graph weights."""

    def __init__(self, graph: CommunicationGraph, name: str, period_s: float, adaptation: AdaptationSchedule):
        self.name = name
        self.period_s = period_s
        self.adaptation = adaptation
        self.in_weights = tuple(graph.in_weights(name))
        self.leader_gain = graph.leader_gain(name)
