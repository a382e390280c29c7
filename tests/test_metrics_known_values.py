"""mjbench.sim.metrics.compute_metrics on small hand-built time series with answers worked out
by hand: which samples the analysis window [t0, t1] takes (both ends in, to 1e-9 s), each
metric of the metrics object over those samples alone, and the rules for None (a bare cart
has no pendulum metric, a law without weights no max_weight_norm, a law without a reference
no reference error).

The series has a record period of 0.5 s (exact in binary) and the window [1.0, 2.5] s: samples
2..5 (t = 1.0, 1.5, 2.0, 2.5 s). Every sample outside it carries values large enough that
taking it in (a window one sample early, late, wider or narrower) changes every metric.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mjbench.sim.metrics import TimeSeries, compute_metrics, window_mask

PERIOD = 0.5  # s
TIME = np.arange(11) * PERIOD  # 0.0 .. 5.0 s
WINDOW = (1.0, 2.5)
INSIDE = slice(2, 6)
NAN = math.nan


def _column(inside, outside):
    """11 samples: ``inside`` (4 values) at t = 1.0 .. 2.5 s, ``outside`` everywhere else."""
    values = np.full(TIME.size, outside, dtype=float)
    values[INSIDE] = inside
    return values


# the leader's y0 (m) and each agent's errors inside the window, chosen for round answers
Y0 = _column([0.0, 0.1, 0.2, 0.3], 0.0)
E1 = np.array([3.0, -1.0, 1.0, -3.0]) * 0.01  # y_1 - y0: RMS = 0.01 sqrt((9 + 1 + 1 + 9) / 4) = 0.01 sqrt(5) m
R1 = np.array([1.0, 1.0, -1.0, -1.0]) * 0.02  # y_1 - y_r1: RMS = 0.02 m
E3 = np.array([0.0, 0.0, 0.0, 0.04])  # y_3 - y0: RMS = 0.04 / 2 = 0.02 m
R3 = np.array([-0.01, 0.01, -0.01, 0.01])  # y_3 - y_r3: RMS = 0.01 m


def _series(**changes) -> TimeSeries:
    y1 = Y0.copy()
    y1[INSIDE] += E1
    y1[[0, 1, 6, 7, 8, 9, 10]] = 1.0  # far from y0 and y_r outside
    y2 = Y0.copy()  # agent 2 sits on the leader inside the window: RMS(y - y0) = 0
    y2[[1, 6]] = -1.0
    y3 = Y0.copy()
    y3[INSIDE] += E3
    y3[[1, 6]] = 2.0
    y_r1 = y1.copy()
    y_r1[INSIDE] -= R1
    y_r3 = y3.copy()
    y_r3[INSIDE] -= R3
    y_r3[[1, 6]] = -2.0
    arrays = dict(
        time_s=TIME.copy(),
        agents=("agent1", "agent2", "agent3"),
        output_m=np.column_stack([y1, y2, y3]),
        # agent 2's law reports no reference (NaN), agent 1's y_r is y_1 outside (error 0 there)
        reference_output_m=np.column_stack([y_r1, np.full(TIME.size, NAN), y_r3]),
        leader_output_m=Y0.copy(),
        command_m=np.zeros(TIME.size),
        # RMS(theta_1) = sqrt((0.36 + 0.64 + 0 + 0) / 4) = 0.5 rad; agent 2 is a bare cart (all NaN);
        # agent 3's angle is NaN outside the window only
        angle_rad=np.column_stack([_column([0.6, -0.8, 0.0, 0.0], 3.0), np.full(TIME.size, NAN),
                                   _column([0.1, 0.1, -0.1, -0.1], NAN)]),
        # agent 1 at the 10 V DAC limit twice; agent 3 within 1e-9 V of it once, 2e-9 V short once
        voltage_v=np.column_stack([_column([1.0, -10.0, 10.0, 2.0], 50.0), _column([0.5, -0.5, 0.5, -0.5], 10.0),
                                   _column([10.0 - 5e-10, -(10.0 - 2e-9), 0.0, 3.0], -10.0)]),
        # agent 2's law has no adaptive weights (all NaN); agent 3's NaN outside the window only
        weight_norm=np.column_stack([_column([0.0, 1.5, 2.0, 1.0], 7.0), np.full(TIME.size, NAN),
                                     _column([0.25, 0.5, 0.75, 0.5], NAN)]),
        adaptation_on=np.zeros(TIME.size, dtype=bool),
    )
    arrays.update(changes)
    return TimeSeries(**arrays)


def test_the_window_takes_both_end_samples_and_nothing_outside():
    mask = window_mask(TIME, WINDOW)
    assert np.flatnonzero(mask).tolist() == [2, 3, 4, 5]  # t = 1.0 (first, in) .. 2.5 (last, in); 0.5 and 3.0 out


def test_the_window_ends_are_inclusive_to_one_nanosecond():
    t = np.array([1.0 - 2e-9, 1.0 - 5e-10, 1.5, 2.0 + 5e-10, 2.0 + 2e-9])
    assert window_mask(t, (1.0, 2.0)).tolist() == [False, True, True, True, False]
    ones = np.ones((5, 1))
    series = TimeSeries(time_s=t, agents=("a",), output_m=0 * ones, reference_output_m=0 * ones,
                        leader_output_m=np.zeros(5), command_m=np.zeros(5), angle_rad=NAN * ones,
                        voltage_v=np.array([[1000.0], [1.0], [2.0], [4.0], [2000.0]]), weight_norm=NAN * ones,
                        adaptation_on=np.zeros(5, dtype=bool))
    assert compute_metrics(series, (1.0, 2.0))["agents"]["a"]["max_abs_voltage_v"] == 4.0


def test_every_metric_over_the_window_has_its_hand_computed_value():
    metrics = compute_metrics(_series(), WINDOW)
    assert metrics["window_s"] == [1.0, 2.5] and list(metrics["agents"]) == ["agent1", "agent2", "agent3"]
    a1, a2, a3 = (metrics["agents"][name] for name in ("agent1", "agent2", "agent3"))
    assert set(a1) == {"rms_tracking_error_m", "rms_reference_error_m", "rms_pendulum_angle_rad", "max_abs_voltage_v",
                       "max_weight_norm", "control_energy_v2_s", "saturated_fraction"}

    assert a1["rms_tracking_error_m"] == pytest.approx(0.01 * math.sqrt(5.0), rel=1e-12)  # RMS(y - y0)
    assert a1["rms_reference_error_m"] == pytest.approx(0.02, rel=1e-12)  # RMS(y - y_r)
    assert a1["rms_pendulum_angle_rad"] == pytest.approx(0.5, rel=1e-15)
    assert a1["max_abs_voltage_v"] == 10.0
    assert a1["max_weight_norm"] == 2.0
    assert a1["control_energy_v2_s"] == pytest.approx((1 + 100 + 100 + 4) * PERIOD, rel=1e-15)  # 102.5 V^2 s
    assert a1["saturated_fraction"] == 0.5  # -10 and +10 of four samples

    assert a2["rms_tracking_error_m"] == 0.0
    assert a2["rms_reference_error_m"] is None  # the law reports no reference
    assert a2["rms_pendulum_angle_rad"] is None  # a bare cart
    assert a2["max_abs_voltage_v"] == 0.5
    assert a2["max_weight_norm"] is None  # a law without adaptive weights
    assert a2["control_energy_v2_s"] == pytest.approx(4 * 0.25 * PERIOD, rel=1e-15)  # 0.5 V^2 s
    assert a2["saturated_fraction"] == 0.0  # its 10 V samples are all outside the window

    assert a3["rms_tracking_error_m"] == pytest.approx(0.02, rel=1e-12)
    assert a3["rms_reference_error_m"] == pytest.approx(0.01, rel=1e-12)
    assert a3["rms_pendulum_angle_rad"] == pytest.approx(0.1, rel=1e-15)  # NaN outside the window does not matter
    assert a3["max_abs_voltage_v"] == 10.0 - 5e-10
    assert a3["max_weight_norm"] == 0.75
    assert a3["control_energy_v2_s"] == pytest.approx(((10 - 5e-10) ** 2 + (10 - 2e-9) ** 2 + 0 + 9) * PERIOD, rel=1e-15)
    assert a3["saturated_fraction"] == 0.25  # |u| >= 10 - 1e-9 V: 10 - 5e-10 counts, 10 - 2e-9 does not


def test_the_pendulum_rule_follows_the_angle_column_not_the_name():
    """An agent gets pendulum metrics exactly when its angle has a value in the window."""
    angles = _series().angle_rad.copy()
    angles[:, [0, 1]] = angles[:, [1, 0]]  # agent 1 bare, agent 2 with agent 1's pendulum
    metrics = compute_metrics(_series(angle_rad=angles), WINDOW)["agents"]
    assert metrics["agent1"]["rms_pendulum_angle_rad"] is None
    assert metrics["agent2"]["rms_pendulum_angle_rad"] == pytest.approx(0.5, rel=1e-15)
    assert metrics["agent3"]["rms_pendulum_angle_rad"] == pytest.approx(0.1, rel=1e-15)
    # an angle with values only outside the window: no pendulum metric over it
    angles[INSIDE, 2] = NAN
    angles[:2, 2] = angles[6:, 2] = 0.2
    assert compute_metrics(_series(angle_rad=angles), WINDOW)["agents"]["agent3"]["rms_pendulum_angle_rad"] is None


def test_the_voltage_limit_sets_what_counts_as_saturated():
    metrics = compute_metrics(_series(), WINDOW, voltage_limit_v=2.0)["agents"]
    assert metrics["agent1"]["saturated_fraction"] == 0.75  # |u| of 10, 10, 2 reach 2 V; 1 does not
    assert metrics["agent2"]["saturated_fraction"] == 0.0
    assert metrics["agent3"]["saturated_fraction"] == 0.75


def test_a_window_shifted_by_one_sample_changes_every_agents_metrics():
    """The known answers above belong to samples 2..5 only: moving either end by one record
    period (in or out) gives other values for every agent (here, as a check of the fixture)."""
    base = compute_metrics(_series(), WINDOW)["agents"]
    for window in ((0.5, 2.5), (1.5, 2.5), (1.0, 2.0), (1.0, 3.0), (1.5, 3.0), (0.5, 2.0)):
        shifted = compute_metrics(_series(), window)["agents"]
        for name in base:
            changed = [key for key in base[name] if shifted[name][key] != base[name][key]]
            assert changed, (window, name)


def test_a_window_with_no_samples_is_refused():
    with pytest.raises(ValueError, match=r"^no samples in the analysis window \[5\.2, 6\.0\] s$"):
        compute_metrics(_series(), (5.2, 6.0))


def test_one_sample_in_the_window_has_no_energy():
    metrics = compute_metrics(_series(), (1.5, 1.5))["agents"]
    assert metrics["agent1"]["control_energy_v2_s"] == 0.0  # no record period to hold it for
    assert metrics["agent1"]["max_abs_voltage_v"] == 10.0 and metrics["agent1"]["saturated_fraction"] == 1.0
    assert metrics["agent1"]["rms_tracking_error_m"] == pytest.approx(0.01, rel=1e-12)
