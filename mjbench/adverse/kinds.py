"""The one table of fault kinds and run-monitor failure kinds.

Every fault kind is listed here once, with

* ``id``: its number in the compiled controller (``kernel.c``'s ``F_<NAME>`` enum, checked
  against that enum by tests/test_fault_kinds.py; the kernel refuses an id it does not know);
* ``target``: what it acts on, which decides the fields that name the target in a scenario
  (:data:`TARGET_FIELDS`) and where it applies: ``sensor`` an encoder reading, ``actuator`` a
  commanded voltage, ``message`` the message an agent sends, ``link`` one directed link;
* ``parameters``: its own fields in the scenario schema besides the target and the window
  ``start_s`` / ``end_s`` (the schema's model for the kind must have exactly these);
* ``kernel_value``: the parameter the kernel gets as ``mjbFault.a`` (None: 0);
* ``draws``: ``normal`` or ``uniform`` for a random fault (one draw per active control tick).

Users of the table: the scenario schema (:mod:`mjbench.scenario.adverse_schema`, which
checks its models against it), the reference injector (:mod:`mjbench.adverse.faults`, one
handler per kind, checked at import) and the compiled controller's tables
(:mod:`mjbench.fast.faults`). Adding a kind: a row here, the schema model, the handler in
faults.py, the ``F_`` enum entry and its ``case`` in kernel.c (``fault_kind_known`` and the
switch of its target); the tests fail until all are there.

This module imports nothing from mjbench, so every layer may use it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class FaultKind:
    name: str
    id: int
    target: str
    parameters: tuple[str, ...] = ()
    kernel_value: str | None = None
    draws: str | None = None


TARGET_FIELDS = {
    "sensor": ("agent", "channel"),
    "actuator": ("agent",),
    "message": ("agent",),
    "link": ("sender", "receiver"),
}

FAULT_KINDS: tuple[FaultKind, ...] = (
    FaultKind("sensor_bias", 0, "sensor", ("value",), "value"),
    FaultKind("sensor_drift", 1, "sensor", ("rate_per_s",), "rate_per_s"),
    FaultKind("sensor_noise", 2, "sensor", ("std",), "std", draws="normal"),
    FaultKind("sensor_stuck", 3, "sensor"),
    FaultKind("sensor_dropout", 4, "sensor", ("probability",), "probability", draws="uniform"),
    FaultKind("actuator_bias", 10, "actuator", ("volts",), "volts"),
    FaultKind("actuator_gain", 11, "actuator", ("gain",), "gain"),
    FaultKind("actuator_saturation", 12, "actuator", ("limit_v",), "limit_v"),
    FaultKind("actuator_deadzone", 13, "actuator", ("width_v",), "width_v"),
    FaultKind("link_delay", 30, "link", ("delay_s",)),  # the kernel gets delay_steps instead
    FaultKind("link_loss", 32, "link", ("probability",), "probability", draws="uniform"),
    FaultKind("link_cut", 31, "link"),
    # value_m, when given, replaces offset_m (mjbFault.has_value)
    FaultKind("false_reference", 20, "message", ("offset_m", "value_m"), "offset_m"),
)

FAULT_KIND = {kind.name: kind for kind in FAULT_KINDS}
FAULT_KIND_NAMES = tuple(FAULT_KIND)


def fault_target(fault) -> str:
    """What a fault of the scenario acts on (``sensor``, ``actuator``, ``message``, ``link``)."""
    return FAULT_KIND[fault.kind].target


# What the run monitor (mjbench.adverse.monitors.RunMonitor) reports as a failure; the
# scenario's safety.failures picks among them, the figures mark them.
FAILURE_KINDS = ("pendulum_limit", "stop_contact", "cart_contact", "voltage_saturation", "nonfinite", "mujoco_warning")

# The failures with a start and an end (``<kind>_cleared``), all found by the run monitor
# (mjbench.adverse.monitors.RunMonitor, its contacts by ContactRule): what the leaderboard
# counts as a failed run.
ONSET_KINDS = ("pendulum_limit", "stop_contact", "cart_contact")

# Quanser's own safety limit for the IP02 pendulums (docs/platform.md): the default of
# safety.pendulum_limit_rad, and the limit of the log's pendulum events.
PENDULUM_LIMIT_DEG = 20.0
PENDULUM_LIMIT_RAD = math.radians(PENDULUM_LIMIT_DEG)
