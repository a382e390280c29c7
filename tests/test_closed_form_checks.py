"""Closed-form checks of things that only golden files or the reference-vs-kernel comparisons
watched before: the metrics' analysis window (which samples count), the actuator gain fault in
the compiled kernel (applied = gain x commanded while active, then the 10 V clip) and the paper
scenario's leader (thesis eq. 2.25, tau = 1 s) as a run records it."""

import math

from pathlib import Path

import mujoco
import numpy as np
import pytest

from mjbench.control.network_setup import make_agents
from mjbench.scenario.parts import communication_graph, gain_settings, plant_parts
from mjbench.platform.builder import build_plant
from mjbench.scenario import load_scenario
from mjbench.sim.callbacks import control_callback
from mjbench.sim.dispatcher import AdaptationSchedule
from mjbench.sim.metrics import TimeSeries, compute_metrics
from mjbench.runner import make_dispatcher, run_scenario
from fast_path import fast_path_or_skip

REPO = Path(__file__).resolve().parents[1]


def _sum_of_squares(n: int) -> int:
    """1^2 + ... + n^2."""
    return n * (n + 1) * (2 * n + 1) // 6


def test_metrics_use_exactly_the_samples_of_the_window():
    """201 samples at 10 ms, y = t, y0 = 0, y_r = 0, theta = t / 10, one voltage spike at each end
    of the window [0.5, 1.5] s and a larger one just outside each end: the metrics are the closed
    forms over samples 50..150 (both ends included), nothing from the samples 49 and 151."""
    k = np.arange(201)
    t = k / 100.0
    voltage = np.zeros(201)
    voltage[49], voltage[50], voltage[150], voltage[151] = 9.0, 7.0, 8.0, 10.0
    series = TimeSeries(
        time_s=t, agents=("a",), output_m=t[:, None].copy(), reference_output_m=np.zeros((201, 1)),
        leader_output_m=np.zeros(201), command_m=np.zeros(201), angle_rad=(t / 10.0)[:, None],
        voltage_v=voltage[:, None], weight_norm=(t * 2.0)[:, None], adaptation_on=np.ones(201, dtype=bool),
    )
    metrics = compute_metrics(series, (0.5, 1.5), voltage_limit_v=10.0)
    a = metrics["agents"]["a"]
    count = 101
    mean_square = (_sum_of_squares(150) - _sum_of_squares(49)) / count / 100.0**2  # mean of t_k^2, k = 50..150
    assert metrics["window_s"] == [0.5, 1.5]
    assert a["rms_tracking_error_m"] == pytest.approx(np.sqrt(mean_square), rel=1e-14)
    assert a["rms_reference_error_m"] == pytest.approx(np.sqrt(mean_square), rel=1e-14)
    assert a["rms_pendulum_angle_rad"] == pytest.approx(np.sqrt(mean_square) / 10.0, rel=1e-14)
    assert a["max_abs_voltage_v"] == 8.0  # 9 V (t = 0.49 s) and 10 V (t = 1.51 s) are outside
    assert a["max_weight_norm"] == pytest.approx(3.0, rel=1e-15)  # 2 t at t = 1.5 s
    assert a["control_energy_v2_s"] == pytest.approx((7.0**2 + 8.0**2) * 0.01, rel=1e-14)
    assert a["saturated_fraction"] == 0.0


GAIN, START_S, END_S = 0.3, 0.05, 0.15


@pytest.mark.parametrize("implementation", ["reference", "fast"])
def test_actuator_gain_fault_scales_the_commanded_voltage_exactly_while_active(implementation):
    """actuator_gain on agent 1 over [0.05, 0.15) s: applied u = clip(0.3 u_commanded, +/-10 V)
    at every tick inside, clip(u_commanded) outside; the other agents untouched."""
    if implementation == "fast":
        fast_path_or_skip("the compiled controller needs a C compiler")
    fault = f"[{{kind: actuator_gain, agent: agent1, gain: {GAIN}, start_s: {START_S}, end_s: {END_S}}}]"
    scenario = load_scenario(REPO / "scenarios" / "paper.yaml", [
        "leader.command.start_s=0.0", "adaptation.mode=on", f"faults={fault}",
        f"controller.implementation={implementation}"])
    plant = build_plant(plant_parts(scenario))
    schedule = AdaptationSchedule(scenario.adaptation.mode, scenario.adaptation.switch_time_s)
    dispatcher = make_dispatcher(scenario, plant, communication_graph(scenario), make_agents(plant_parts(scenario), gain_settings(scenario)), schedule)
    assert (type(dispatcher).__name__ == "FastNetworkDispatcher") == (implementation == "fast")
    data = plant.make_data()
    dispatcher.start(data)
    limit = scenario.platform.motor.voltage_limit_v
    period = scenario.control.period_s
    inside = outside = 0
    with control_callback(dispatcher):
        for _ in range(int(round(0.25 / period))):
            mujoco.mj_step(plant.model, data)
            latest = dispatcher.latest
            commanded = np.asarray(latest.commanded_voltages_v, dtype=float)
            applied = np.asarray(latest.voltages_v, dtype=float)
            active = START_S - 1e-12 <= latest.time_s < END_S - 1e-12
            expected = np.clip(commanded, -limit, limit)
            if active:
                expected[0] = np.clip(GAIN * commanded[0], -limit, limit)
                inside += abs(commanded[0]) > 1e-3
            else:
                outside += 1
            assert np.array_equal(applied, expected), (latest.time_s, applied, commanded)
    assert inside >= 90 and outside >= 140  # the fault acted on a non-zero voltage at almost every tick


def test_the_paper_run_s_leader_is_eq_2_25_with_a_one_second_time_constant():
    """The recorded y0 of scenarios/paper.yaml (compiled kernel where available): 0 before the
    square wave starts at 10 s, then y0(t) = A (1 - exp(-(t - 10 s) / 1 s)), A = 0.10 m."""
    scenario = load_scenario(REPO / "scenarios" / "paper.yaml", ["duration=14", "analysis.window_start_s=1"])
    series = run_scenario(scenario, progress=False).series
    t, y0 = series.time_s, series.leader_output_m
    before, after = t < 10.0 - 1e-9, t >= 10.0 - 1e-9
    assert after.sum() >= 300 and np.all(y0[before] == 0.0)
    expected = 0.10 * (1.0 - np.exp(-(t[after] - 10.0) / 1.0))
    assert np.max(np.abs(y0[after] - expected)) <= 1e-12
    assert y0[-1] == pytest.approx(0.10 * (1.0 - math.exp(-(t[-1] - 10.0))), rel=1e-12)
