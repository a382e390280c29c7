"""Apply a scenario's faults inside the dispatcher: to encoder readings, voltages and messages.

Where each kind acts, once per control tick at time t:

* sensor faults change the quantized encoder reading (position in m, angle in rad) before
  the derivative filter, so the estimated velocities see them too;
* actuator faults change the voltage the controller commanded, before the +/-10 V DAC clip;
* a ``false_reference`` agent sends y_r + offset (or a fixed value) to every out-neighbour;
* link faults act on one directed link j -> i (``sender: leader`` for the leader's link):
  delay (whole control periods, history kept from t = 0, 0 before the first message),
  loss and cut (the receiver holds the last message it got).

Random faults use one ``numpy.random.Generator`` per fault, spawned from the scenario seed
(SeedSequence), so adding a fault never changes another fault's draws.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

LEADER = "leader"


@dataclass(frozen=True)
class FaultEvent:
    """A fault became active (``fault_start``) or inactive (``fault_end``) at ``time_s``."""

    time_s: float
    kind: str
    fault: str
    target: str


def _target(fault) -> str:
    if hasattr(fault, "sender"):
        return f"{fault.sender}->{fault.receiver}"
    channel = getattr(fault, "channel", None)
    return f"{fault.agent}/{channel}" if channel else fault.agent


class FaultInjector:
    """The scenario's faults, applied by :class:`~mjbench.sim.dispatcher.NetworkDispatcher`.

    Args:
        faults: the scenario's ``faults`` entries.
        names: agent names in dispatcher order.
        channel_index: ``channel_index[agent][channel]`` -> index in the readings vector.
        period_s: control period T (s).
        seed: the scenario seed.
    """

    def __init__(self, faults, names, channel_index: dict, period_s: float, seed: int):
        self.faults = tuple(faults)
        self.names = tuple(names)
        self.index = {name: k for k, name in enumerate(self.names)}
        self.channel_index = channel_index
        self.period_s = period_s
        streams = np.random.SeedSequence(seed).spawn(len(self.faults))
        self.rngs = [np.random.default_rng(s) for s in streams]
        self.state: list[dict] = [{} for _ in self.faults]
        self.was_active = [False] * len(self.faults)
        self.events: list[FaultEvent] = []
        self.history: dict[tuple[str, str], deque] = {}
        for fault in self.faults:
            if fault.kind == "link_delay":
                steps = max(1, int(round(fault.delay_s / period_s)))
                key = (fault.sender, fault.receiver)
                longest = max(steps, self.history[key].maxlen - 1) if key in self.history else steps
                self.history[key] = deque([0.0] * (longest + 1), maxlen=longest + 1)
        self.last_delivered: dict[tuple[str, str], float] = {}

    def begin_tick(self, t: float) -> None:
        """Note faults starting or ending at this tick (as events)."""
        for k, fault in enumerate(self.faults):
            active = fault.active(t)
            if active != self.was_active[k]:
                self.events.append(FaultEvent(t, "fault_start" if active else "fault_end", fault.kind, _target(fault)))
                self.was_active[k] = active

    # --- sensors ------------------------------------------------------------------------

    def corrupt_readings(self, t: float, readings: np.ndarray) -> np.ndarray:
        """Encoder readings after the sensor faults (vector in the sensors' channel order)."""
        for k, fault in enumerate(self.faults):
            if not fault.kind.startswith("sensor_"):
                continue
            i = self.channel_index[fault.agent][fault.channel]
            state = self.state[k]
            if not fault.active(t):
                state.pop("held", None)
                state["last"] = readings[i]
                continue
            if fault.kind == "sensor_bias":
                readings[i] += fault.value
            elif fault.kind == "sensor_drift":
                readings[i] += fault.rate_per_s * (t - fault.start_s)
            elif fault.kind == "sensor_noise":
                readings[i] += self.rngs[k].normal(0.0, fault.std)
            elif fault.kind == "sensor_stuck":
                readings[i] = state.setdefault("held", state.get("last", readings[i]))
            elif fault.kind == "sensor_dropout":
                if self.rngs[k].random() < fault.probability and "last" in state:
                    readings[i] = state["last"]
            state["last"] = readings[i]
        return readings

    # --- actuators ----------------------------------------------------------------------

    def actuate(self, t: float, voltages: np.ndarray) -> np.ndarray:
        """Applied voltages after the actuator faults (before the DAC clip)."""
        for fault in self.faults:
            if not fault.kind.startswith("actuator_") or not fault.active(t):
                continue
            i = self.index[fault.agent]
            if fault.kind == "actuator_bias":
                voltages[i] += fault.volts
            elif fault.kind == "actuator_gain":
                voltages[i] *= fault.gain
            elif fault.kind == "actuator_saturation":
                voltages[i] = min(max(voltages[i], -fault.limit_v), fault.limit_v)
            elif fault.kind == "actuator_deadzone":
                u = voltages[i]
                voltages[i] = 0.0 if abs(u) <= fault.width_v else u - np.sign(u) * fault.width_v
        return voltages

    # --- communication ------------------------------------------------------------------

    def sent_messages(self, t: float, messages: list[float], y0: float) -> list[float]:
        """What each agent sends: its y_r, or the false value of a misbehaving agent.

        Also appends this tick's messages (and y0 for leader links) to the delayed links' history.
        """
        sent = list(messages)
        for fault in self.faults:
            if fault.kind == "false_reference" and fault.active(t):
                i = self.index[fault.agent]
                sent[i] = fault.value_m if fault.value_m is not None else sent[i] + fault.offset_m
        for (sender, receiver), history in self.history.items():
            history.append(y0 if sender == LEADER else sent[self.index[sender]])
        return sent

    def deliver(self, t: float, sender: str, receiver: str, value: float) -> float:
        """The message the receiver gets on the link sender -> receiver at t."""
        key = (sender, receiver)
        for k, fault in enumerate(self.faults):
            if not fault.kind.startswith("link_") or (fault.sender, fault.receiver) != key or not fault.active(t):
                continue
            if fault.kind == "link_delay":
                steps = max(1, int(round(fault.delay_s / self.period_s)))
                value = self.history[key][-1 - steps]
            elif fault.kind == "link_cut":
                value = self.last_delivered.get(key, 0.0)
            elif fault.kind == "link_loss":
                if self.rngs[k].random() < fault.probability:
                    value = self.last_delivered.get(key, 0.0)
        self.last_delivered[key] = value
        return value
