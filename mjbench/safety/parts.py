"""The plain parts a safety filter is built from (resolved from a scenario's ``safety.filter``)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class RangeSensorParts:
    """The track's distance sensor between two adjacent carts (one per pair, independent of the
    carts' encoders and of the network messages).

    A reading is the gap between the two cart bodies (m) plus zero-mean Gaussian noise of
    standard deviation ``noise_std_m`` (m), quantized to ``resolution_m`` (m); its rate (m/s)
    is the first-order derivative filter of :class:`mjbench.platform.sensors.DerivativeFilter`
    with corner ``rate_filter_cutoff_hz`` (Hz) applied to the readings.
    """

    resolution_m: float
    noise_std_m: float
    rate_filter_cutoff_hz: float


@dataclass(frozen=True)
class FilterParts:
    """A control barrier function filter's settings.

    Attributes:
        end_margin_m: the distance each cart body keeps from the end stops (m).
        spacing_m: the distance each pair of adjacent cart bodies keeps (m), or None (no
            spacing constraint: then no range sensor is needed).
        class_k_gain_per_s: alpha (1/s) of the barrier condition h' >= -alpha h.
        braking_m_s2: a_b (m/s^2), the deceleration the barrier plans to stop with (each cart;
            a pair closes at most at 2 a_b).
        range_sensor: the range sensor's settings, or None.
        velocity_cutoff_hz: the corner (Hz) of the filter's own first-order derivative filter on
            its cart's position reading: the velocity it uses (the encoders' velocity filter lags
            tens of ms, a late brake).
        episode_gap_s: two actions of the filter closer than this (s) are one episode (one
            ``safety_filter_active`` event).
    """

    end_margin_m: float
    spacing_m: float | None
    class_k_gain_per_s: float
    braking_m_s2: float
    range_sensor: RangeSensorParts | None
    velocity_cutoff_hz: float = 50.0
    episode_gap_s: float = 0.1

    def settings(self) -> dict:
        """The settings as plain values (metrics.json)."""
        return {
            "end_margin_m": self.end_margin_m,
            "spacing_m": self.spacing_m,
            "class_k_gain_per_s": self.class_k_gain_per_s,
            "braking_m_s2": self.braking_m_s2,
            "range_sensor": None if self.range_sensor is None else {
                "resolution_m": self.range_sensor.resolution_m,
                "noise_std_m": self.range_sensor.noise_std_m,
                "rate_filter_cutoff_hz": self.range_sensor.rate_filter_cutoff_hz,
            },
            "velocity_cutoff_hz": self.velocity_cutoff_hz,
            "episode_gap_s": self.episode_gap_s,
        }
