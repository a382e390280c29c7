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
4. the actuator faults, the +/-10 V DAC clip, and the voltages are written to the motors and
   held until the next tick; the leader advances to t + T.

The laws are :class:`mjbench.laws.Law` objects (:mod:`mjbench.laws.api` has the contract).
An exception inside a law, or a return value of the wrong type, becomes a
:class:`~mjbench.laws.api.LawError` naming the law, the agent and the time; the runner
closes its sinks (the log stays readable) and the CLI exits with code 2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mjbench.control.agent_law import DistributedAdaptiveAgent
from mjbench.control.graph import CommunicationGraph
from mjbench.laws.api import Command, Inputs, LawError, check_command, law_label
from mjbench.platform.builder import Plant
from mjbench.platform.sensors import CartSensors
from mjbench.scenario.schema import Scenario
from mjbench.sim.leader import Leader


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
        self.laws = [_as_law(agents[name], scenario, name, adaptation) for name in self.names]
        self.agents = self.laws  # the name the recorder, sinks and tests use
        self.law_name = law_label(self.laws[0]) if self.laws else ""
        self.period_s = scenario.control.period_s
        self.voltage_limit_v = scenario.platform.motor.voltage_limit_v
        self.actuators = np.array([plant.cart(name).actuator for name in self.names])
        cart_order = [plant.cart(name) for name in self.names]
        self.sensors = CartSensors(cart_order, scenario.sensors, self.period_s)
        self.leader = Leader(scenario.leader, self.period_s)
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

    def weight_norms(self) -> np.ndarray:
        """||What_i|| (Frobenius) of every agent whose law has adaptive weights, NaN otherwise, shape (N,)."""
        out = np.full(len(self.laws), np.nan)
        for k, law in enumerate(self.laws):
            W = getattr(law, "W_hat", None)
            if W is not None:
                out[k] = np.linalg.norm(W)
        return out

    def start(self, data) -> None:
        """Reset the sensors at the initial positions; call after the plant's reset, before stepping."""
        self.sensors.reset(data)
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
        self.messages = list(state["messages"])
        self.last_tick = state["last_tick"]
        self.latest = state["latest"]

    # --- the callback ----------------------------------------------------------------

    def __call__(self, model, data) -> None:
        tick = int(math.floor(data.time / self.period_s + 1e-6))  # the period that contains data.time
        if tick <= self.last_tick:
            return  # another mj_forward within the same control period: keep the held voltages
        self.last_tick = tick
        self.tick(data, tick * self.period_s)

    def tick(self, data, t: float) -> None:
        """One control period starting at ``t`` (see the module docstring)."""
        faults = self.faults
        if faults is not None:
            faults.begin_tick(t)
            measurements = self.sensors.measure(data, corrupt=lambda readings: faults.corrupt_readings(t, readings))
        else:
            measurements = self.sensors.measure(data)
        for x in measurements:
            x.setflags(write=False)
        messages = self.messages
        y0 = self.leader.output_m
        sent = messages if faults is None else faults.sent_messages(t, messages, y0)
        n = len(self.laws)
        commanded = np.empty(n)
        references = np.empty(n)
        outgoing = [0.0] * n
        everyone = tuple(measurements) if any(self.global_view) else None
        for k, law in enumerate(self.laws):
            if faults is None:
                neighbour_messages = tuple([sent[j] for j in self.in_neighbours[k]])
                leader_message = y0 if self.leader_gains[k] else None
            else:
                receiver = self.names[k]
                neighbour_messages = tuple([faults.deliver(t, self.names[j], receiver, sent[j]) for j in self.in_neighbours[k]])
                leader_message = faults.deliver(t, "leader", receiver, y0) if self.leader_gains[k] else None
            inputs = Inputs(t, measurements[k], neighbour_messages, leader_message,
                            everyone if self.global_view[k] else None)
            try:
                command = law.step(inputs)
            except LawError:
                raise
            except Exception as error:  # noqa: BLE001 - a law's bug, reported by name
                raise LawError(
                    f"law {law_label(law)!r}, agent {self.names[k]!r}, t = {t:.3f} s: step() raised "
                    f"{type(error).__name__}: {error}"
                ) from error
            command = check_command(command, law_label(law), self.names[k], t)
            commanded[k] = command[0]
            outgoing[k] = command[1]
            references[k] = math.nan if command[2] is None else command[2]
        applied = commanded.copy() if faults is None else faults.actuate(t, commanded.copy())
        np.clip(applied, -self.voltage_limit_v, self.voltage_limit_v, out=applied)
        data.ctrl[self.actuators] = applied
        command_m = self.leader.command(t)
        adaptation_on = any(law.adaptation_on(t) for law in self.laws if hasattr(law, "adaptation_on"))
        self.latest = TickRecord(t, tuple(measurements), references, y0, command_m, applied, adaptation_on, commanded,
                                 np.array(messages, dtype=float))
        self.messages = outgoing
        self.leader.advance(t)
        if self.on_tick is not None:
            self.on_tick(self)


def _as_law(agent, scenario, name: str, adaptation: AdaptationSchedule):
    """A law object: a Law as it is, a bare DistributedAdaptiveAgent wrapped as the thesis law."""
    if isinstance(agent, DistributedAdaptiveAgent):
        from mjbench.laws.thesis import ThesisLaw

        law = ThesisLaw.__new__(ThesisLaw)
        law._settings = {}
        law.reference_discretization = agent.reference_discretization
        law.agent = agent
        law.context = _WrappedContext(scenario, name, adaptation)
        law._a = law.context.in_weights
        law._k = law.context.leader_gain
        law._y_ref_at_tick = agent.y_ref
        return law
    return agent


class _WrappedContext:
    """The little a wrapped DistributedAdaptiveAgent needs: period, schedule, graph weights."""

    def __init__(self, scenario, name, adaptation):
        from mjbench.control.from_scenario import communication_graph

        graph = communication_graph(scenario)
        self.name = name
        self.period_s = scenario.control.period_s
        self.adaptation = adaptation
        self.in_weights = tuple(graph.in_weights(name))
        self.leader_gain = graph.leader_gain(name)
