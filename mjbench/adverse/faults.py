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

The kinds, their targets and parameters are the table :mod:`mjbench.adverse.kinds`; each has
one handler below (``SENSOR``, ``ACTUATOR``, ``MESSAGE``, ``LINK``), checked against the table
at import.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from mjbench.adverse.kinds import FAULT_KINDS, fault_target

LEADER = "leader"


def delay_steps(fault, period_s: float) -> int:
    """A ``link_delay``'s delay in whole control periods (at least 1)."""
    return max(1, int(round(fault.delay_s / period_s)))


@dataclass(frozen=True)
class FaultEvent:
    """A fault became active (``fault_start``) or inactive (``fault_end``) at ``time_s``."""

    time_s: float
    kind: str
    fault: str
    target: str


def _target(fault) -> str:
    """The fault's target as its events name it: ``agent1/angle``, ``agent2``, ``leader->agent1``."""
    target = fault_target(fault)
    if target == "link":
        return f"{fault.sender}->{fault.receiver}"
    return f"{fault.agent}/{fault.channel}" if target == "sensor" else fault.agent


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
        self.targets = [fault_target(fault) for fault in self.faults]
        self.state: list[dict] = [{} for _ in self.faults]
        self.was_active = [False] * len(self.faults)
        self.events: list[FaultEvent] = []
        self.history: dict[tuple[str, str], deque] = {}
        for fault in self.faults:
            if fault.kind == "link_delay":
                steps = delay_steps(fault, period_s)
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
            if self.targets[k] != "sensor":
                continue
            i = self.channel_index[fault.agent][fault.channel]
            state = self.state[k]
            if not fault.active(t):
                state.pop("held", None)
                state["last"] = readings[i]
                continue
            readings[i] = SENSOR[fault.kind](fault, t, readings[i], self.rngs[k], state)
            state["last"] = readings[i]
        return readings

    # --- actuators ----------------------------------------------------------------------

    def actuate(self, t: float, voltages: np.ndarray) -> np.ndarray:
        """Applied voltages after the actuator faults (before the DAC clip)."""
        for k, fault in enumerate(self.faults):
            if self.targets[k] != "actuator" or not fault.active(t):
                continue
            i = self.index[fault.agent]
            voltages[i] = ACTUATOR[fault.kind](fault, voltages[i])
        return voltages

    # --- communication ------------------------------------------------------------------

    def sent_messages(self, t: float, messages: list[float], y0: float) -> list[float]:
        """What each agent sends: its y_r, or the false value of a misbehaving agent.

        Also appends this tick's messages (and y0 for leader links) to the delayed links' history.
        """
        sent = list(messages)
        for k, fault in enumerate(self.faults):
            if self.targets[k] == "message" and fault.active(t):
                i = self.index[fault.agent]
                sent[i] = MESSAGE[fault.kind](fault, sent[i])
        for (sender, receiver), history in self.history.items():
            history.append(y0 if sender == LEADER else sent[self.index[sender]])
        return sent

    def deliver(self, t: float, sender: str, receiver: str, value: float) -> float:
        """The message the receiver gets on the link sender -> receiver at t."""
        key = (sender, receiver)
        for k, fault in enumerate(self.faults):
            if self.targets[k] != "link" or (fault.sender, fault.receiver) != key or not fault.active(t):
                continue
            value = LINK[fault.kind](self, fault, key, value, self.rngs[k])
        self.last_delivered[key] = value
        return value


# One handler per fault kind of the table (mjbench.adverse.kinds), by target; the arithmetic
# and the order of the random draws are what kernel.c ports.

def _sensor_stuck(fault, t, x, rng, state):
    return state.setdefault("held", state.get("last", x))


def _sensor_dropout(fault, t, x, rng, state):
    if rng.random() < fault.probability and "last" in state:
        return state["last"]
    return x


SENSOR = {  # (fault, t, reading, rng, state) -> the reading
    "sensor_bias": lambda fault, t, x, rng, state: x + fault.value,
    "sensor_drift": lambda fault, t, x, rng, state: x + fault.rate_per_s * (t - fault.start_s),
    "sensor_noise": lambda fault, t, x, rng, state: x + rng.normal(0.0, fault.std),
    "sensor_stuck": _sensor_stuck,
    "sensor_dropout": _sensor_dropout,
}


def _deadzone(fault, u):
    return 0.0 if abs(u) <= fault.width_v else u - np.sign(u) * fault.width_v


ACTUATOR = {  # (fault, commanded voltage) -> the applied voltage
    "actuator_bias": lambda fault, u: u + fault.volts,
    "actuator_gain": lambda fault, u: u * fault.gain,
    "actuator_saturation": lambda fault, u: min(max(u, -fault.limit_v), fault.limit_v),
    "actuator_deadzone": _deadzone,
}

MESSAGE = {  # (fault, the message) -> what the agent sends
    "false_reference": lambda fault, m: fault.value_m if fault.value_m is not None else m + fault.offset_m,
}


def _link_delay(injector, fault, key, value, rng):
    return injector.history[key][-1 - delay_steps(fault, injector.period_s)]


def _link_loss(injector, fault, key, value, rng):
    if rng.random() < fault.probability:
        return injector.last_delivered.get(key, 0.0)
    return value


LINK = {  # (injector, fault, (sender, receiver), the message, rng) -> what the receiver gets
    "link_delay": _link_delay,
    "link_cut": lambda injector, fault, key, value, rng: injector.last_delivered.get(key, 0.0),
    "link_loss": _link_loss,
}

HANDLERS = {"sensor": SENSOR, "actuator": ACTUATOR, "message": MESSAGE, "link": LINK}


def _check_handlers() -> None:
    for target, handlers in HANDLERS.items():
        listed = {kind.name for kind in FAULT_KINDS if kind.target == target}
        if set(handlers) != listed:
            raise ImportError(f"FaultInjector's {target} handlers {sorted(handlers)} are not the table's {sorted(listed)}")


_check_handlers()
