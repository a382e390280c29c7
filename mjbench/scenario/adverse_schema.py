"""Scenario sections for adverse conditions (``faults``) and the run's own safety (``safety``).

Every fault has a ``kind``, the agent (or link) it hits, and an active interval
[``start_s``, ``end_s``) (``end_s`` null: to the end). Several may be combined; they apply in
the order listed. Random faults draw from one generator seeded by the scenario's ``seed``.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal, Union, get_args

from pydantic import Field, model_validator

from mjbench.adverse.kinds import (
    FAILURE_KINDS, FAULT_KIND, FAULT_KIND_NAMES, PENDULUM_LIMIT_RAD, TARGET_FIELDS,
)
from mjbench.scenario.schema_base import FiniteFloat, NonNegativeFloat, PositiveFloat, Strict

AgentName = Annotated[str, Field(pattern=r"^[A-Za-z][A-Za-z0-9_]{0,31}$")]
Probability = Annotated[float, Field(ge=0.0, le=1.0)]


class _Timed(Strict):
    start_s: NonNegativeFloat = 0.0
    end_s: PositiveFloat | None = None

    @model_validator(mode="after")
    def _ordered(self):
        if self.end_s is not None and self.end_s <= self.start_s:
            raise ValueError(f"end_s ({self.end_s}) must be after start_s ({self.start_s})")
        return self

    def active(self, t: float) -> bool:
        return t >= self.start_s - 1e-12 and (self.end_s is None or t < self.end_s - 1e-12)


class _SensorFault(_Timed):
    agent: AgentName
    channel: Literal["position", "angle"] = "position"


class SensorBias(_SensorFault):
    """Reading + ``value`` (m or rad)."""

    kind: Literal["sensor_bias"]
    value: FiniteFloat


class SensorDrift(_SensorFault):
    """Reading + ``rate_per_s`` (t - start_s) (m/s or rad/s)."""

    kind: Literal["sensor_drift"]
    rate_per_s: FiniteFloat


class SensorNoise(_SensorFault):
    """Reading + N(0, ``std``^2), seeded (m or rad)."""

    kind: Literal["sensor_noise"]
    std: Annotated[float, Field(gt=0.0, le=10.0)]


class SensorStuck(_SensorFault):
    """The reading freezes at its value when the fault starts."""

    kind: Literal["sensor_stuck"]


class SensorDropout(_SensorFault):
    """Each sample is lost with ``probability`` and the last delivered reading is held (seeded)."""

    kind: Literal["sensor_dropout"]
    probability: Probability


class _ActuatorFault(_Timed):
    agent: AgentName


class ActuatorBias(_ActuatorFault):
    """Applied voltage = commanded + ``volts`` (also the 'misbehaving cart' of Ch. 3 on real carts)."""

    kind: Literal["actuator_bias"]
    volts: Annotated[float, Field(ge=-100.0, le=100.0)]


class ActuatorGain(_ActuatorFault):
    """Applied voltage = ``gain`` x commanded (gain < 1: loss of effectiveness)."""

    kind: Literal["actuator_gain"]
    gain: Annotated[float, Field(ge=0.0, le=10.0)]


class ActuatorSaturation(_ActuatorFault):
    """Applied voltage clipped to +/-``limit_v`` (below the 10 V DAC range)."""

    kind: Literal["actuator_saturation"]
    limit_v: Annotated[float, Field(ge=0.0, le=1000.0)]


class ActuatorDeadzone(_ActuatorFault):
    """|u| <= ``width_v`` gives 0 V; outside, u - sign(u) width_v."""

    kind: Literal["actuator_deadzone"]
    width_v: Annotated[float, Field(ge=0.0, le=100.0)]


class _LinkFault(_Timed):
    sender: AgentName  # an agent name, or "leader" for the leader's link
    receiver: AgentName


class LinkDelay(_LinkFault):
    """The receiver gets the sender's message from ``delay_s`` ago (whole control periods; 0 before)."""

    kind: Literal["link_delay"]
    delay_s: Annotated[float, Field(gt=0.0, le=60.0)]


class LinkLoss(_LinkFault):
    """Each message is lost with ``probability``; the receiver holds the last one it got (seeded)."""

    kind: Literal["link_loss"]
    probability: Probability


class LinkCut(_LinkFault):
    """No message gets through; the receiver holds the last one it got before the cut."""

    kind: Literal["link_cut"]


class FalseReference(_Timed):
    """A misbehaving agent sends y_r + ``offset_m`` (or ``value_m`` if given) to its out-neighbours."""

    kind: Literal["false_reference"]
    agent: AgentName
    offset_m: FiniteFloat = 0.0
    value_m: FiniteFloat | None = None


# one model per kind of the table mjbench.adverse.kinds, in the table's order; checked against it
_MODELS = (
    SensorBias, SensorDrift, SensorNoise, SensorStuck, SensorDropout,
    ActuatorBias, ActuatorGain, ActuatorSaturation, ActuatorDeadzone,
    LinkDelay, LinkLoss, LinkCut, FalseReference,
)


def _check_models(models) -> dict:
    """The models by kind, after checking they are the table's kinds with the table's fields."""
    by_kind = {get_args(model.model_fields["kind"].annotation)[0]: model for model in models}
    if tuple(by_kind) != FAULT_KIND_NAMES:
        raise ImportError(f"the fault models {tuple(by_kind)} are not the table's kinds {FAULT_KIND_NAMES}")
    for name, model in by_kind.items():
        spec = FAULT_KIND[name]
        fields = set(model.model_fields) - {"kind", "start_s", "end_s"}
        expected = set(TARGET_FIELDS[spec.target]) | set(spec.parameters)
        if fields != expected:
            raise ImportError(f"fault kind {name!r}: the schema has fields {sorted(fields)}, the table {sorted(expected)}")
    return by_kind


FAULT_MODELS = _check_models(_MODELS)
Fault = Annotated[Union[tuple(FAULT_MODELS.values())], Field(discriminator="kind")]


class RangeSensorConfig(Strict):
    """The track's own distance sensor between each pair of adjacent carts (independent of the
    carts' encoders and of the network): a reading is the gap between the two cart bodies plus
    Gaussian noise, quantized; its rate comes from a first-order derivative filter."""

    resolution_m: PositiveFloat = 1.0e-4
    noise_std_m: NonNegativeFloat = 0.0
    rate_filter_cutoff_hz: PositiveFloat = 10.0


class SafetyFilterConfig(Strict):
    """A safety filter between every law and its actuator (:mod:`mjbench.safety`).

    ``kind: cbf``: the braking-distance control barrier function filter of docs/safety.md keeps
    each cart ``end_margin_m`` off the end stops (from its own encoder readings) and, when
    ``spacing_m`` is set, that far from the carts beside it on the track (from ``range_sensor``).
    ``class_k_gain_per_s`` is alpha of h' >= -alpha h (1/s); ``braking_m_s2`` the deceleration
    it plans to stop with (m/s^2; the voltage limit must be able to give it);
    ``velocity_cutoff_hz`` the corner of its own derivative filter on each cart's position
    reading (Hz), the velocity it uses."""

    kind: Literal["none", "cbf"] = "none"
    end_margin_m: NonNegativeFloat = 0.02
    spacing_m: NonNegativeFloat | None = None
    class_k_gain_per_s: PositiveFloat = 10.0
    braking_m_s2: PositiveFloat = 2.0
    velocity_cutoff_hz: PositiveFloat = 50.0
    range_sensor: RangeSensorConfig | None = None

    @property
    def draws_range_noise(self) -> bool:
        """The filter's range sensors draw noise (numpy's generator): only the reference
        dispatcher runs it, not the compiled controller or its batches."""
        return (self.kind != "none" and self.spacing_m is not None and self.range_sensor is not None
                and self.range_sensor.noise_std_m > 0)

    @model_validator(mode="after")
    def _sensed(self):
        if self.kind == "cbf" and self.spacing_m is not None and self.range_sensor is None:
            raise ValueError(
                "safety.filter.spacing_m needs the distance between adjacent carts, which this plant has no "
                "sensor for: add safety.filter.range_sensor: {} (the track's range sensor) or drop spacing_m"
            )
        return self


class SafetyConfig(Strict):
    """Run monitors. Each detection is an event (log and metrics.json). On a failure listed in
    ``failures``, ``on_failure: stop`` ends the run cleanly there; ``continue`` goes on.
    A non-finite state always stops the run."""

    on_failure: Literal["stop", "continue"] = "continue"
    failures: tuple[Literal[FAILURE_KINDS], ...] = Field(default=("pendulum_limit", "nonfinite", "mujoco_warning"), strict=False)
    pendulum_limit_rad: Annotated[float, Field(gt=0.0, le=math.pi)] = PENDULUM_LIMIT_RAD
    saturation_duration_s: PositiveFloat = 1.0
    check_period_s: PositiveFloat = 0.01
    filter: SafetyFilterConfig = SafetyFilterConfig()
