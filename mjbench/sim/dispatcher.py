"""One control callback for all agents: sensors -> messages -> Table 2.1 controllers -> voltages.

Installed as ``mjcb_control`` (see :mod:`mjbench.sim.callbacks`). MuJoCo calls it on every
``mj_forward``; it acts once per control tick, keyed on simulation time, and otherwise leaves
``data.ctrl`` (the held voltages) alone. At tick k (t = k T):

1. every agent reads its own sensors (quantized encoders, filtered velocities);
2. every agent's message y_ri (its reference model's output) and the leader's y0 are
   collected at t; agent i is handed only its in-neighbours' messages, and y0 only if
   it is leader-connected (k_i = 1): it cannot see anything else;
3. u_i = -K1 x - K2 z - What^T sigma(x) (eq. 2.17), clipped to the +/-10 V DAC range and
   written to the motor; the voltage is held until the next tick;
4. each agent's reference model, integrator and weights, and the leader, advance to t + T.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mjbench.control.agent_law import DistributedAdaptiveAgent
from mjbench.control.graph import CommunicationGraph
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


class NetworkDispatcher:
    """The ``mjcb_control`` callback driving every agent of the network.

    Args:
        scenario: the scenario (timing, sensors, leader, voltage limit).
        plant: the compiled plant (indices of every cart).
        graph: the communication graph (in-neighbours, weights, leader gains).
        agents: one controller per agent name, in ``graph.names`` order.
        adaptation: when the adaptive part is on.
        faults: the scenario's faults, or None (see :mod:`mjbench.adverse.faults`).
    """

    def __init__(
        self,
        scenario: Scenario,
        plant: Plant,
        graph: CommunicationGraph,
        agents: dict[str, DistributedAdaptiveAgent],
        adaptation: AdaptationSchedule,
        faults=None,
    ):
        self.plant = plant
        self.graph = graph
        self.names = tuple(graph.names)
        self.agents = [agents[name] for name in self.names]
        self.adaptation = adaptation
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
        self.leader_gains = [graph.leader_gain(name) for name in self.names]
        self.last_tick = -1
        self.latest = TickRecord()
        self.on_tick = None  # optional hook(dispatcher) after each tick (recording)

    def weight_norms(self) -> np.ndarray:
        """||What_i|| (Frobenius) of every agent, shape (N,)."""
        return np.array([np.linalg.norm(agent.W_hat) for agent in self.agents])

    def start(self, data) -> None:
        """Reset the sensors at the initial positions; call after the plant's reset, before stepping."""
        self.sensors.reset(data)
        self.last_tick = -1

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
        messages = [agent.y_ref for agent in self.agents]
        y0 = self.leader.output_m
        sent = messages if faults is None else faults.sent_messages(t, messages, y0)
        adaptation_on = self.adaptation.is_on(t)
        commanded = np.empty(len(self.agents))
        for k, agent in enumerate(self.agents):
            if faults is None:
                neighbour_messages = [sent[j] for j in self.in_neighbours[k]]
                leader_message = y0 if self.leader_gains[k] else None
            else:
                receiver = self.names[k]
                neighbour_messages = [faults.deliver(t, self.names[j], receiver, sent[j]) for j in self.in_neighbours[k]]
                leader_message = faults.deliver(t, "leader", receiver, y0) if self.leader_gains[k] else None
            args = (measurements[k], neighbour_messages, leader_message, self.in_weights[k], self.leader_gains[k], adaptation_on)
            commanded[k] = agent.control(*args)
            agent.advance(self.period_s, *args)
        applied = commanded.copy() if faults is None else faults.actuate(t, commanded.copy())
        np.clip(applied, -self.voltage_limit_v, self.voltage_limit_v, out=applied)
        data.ctrl[self.actuators] = applied
        command = self.leader.command(t)
        self.latest = TickRecord(t, tuple(measurements), np.array(messages), y0, command, applied, adaptation_on, commanded)
        self.leader.advance(t)
        if self.on_tick is not None:
            self.on_tick(self)
