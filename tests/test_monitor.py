"""The run monitor (mjbench.adverse.monitors.RunMonitor), event by event, on the paper plant's
real MjData: each kind fires once when it starts, says when it clears, and nothing fires
while nothing changes."""

import math

import mujoco
import numpy as np
import pytest

from mjbench.adverse.monitors import RunMonitor
from mjbench.platform.builder import build_plant
from mjbench.scenario.loader import load_scenario
from mjbench.scenario.parts import plant_parts

NAMES = ("agent1", "agent2", "agent3")


@pytest.fixture
def setup(repo_root):
    scenario = load_scenario(f"{repo_root}/scenarios/paper.yaml")
    plant = build_plant(plant_parts(scenario))
    data = plant.make_data()
    mujoco.mj_forward(plant.model, data)
    monitor = RunMonitor(plant, NAMES, scenario.safety, scenario.platform.motor.voltage_limit_v)
    return plant, data, monitor


def _kinds(events):
    return [(e.kind, e.agent) for e in events]


def test_a_quiet_plant_gives_no_events(setup):
    _, data, monitor = setup
    assert [monitor.check(0.01 * k, data) for k in range(5)] == [[]] * 5


def test_pendulum_limit_fires_once_and_clears(setup):
    plant, data, monitor = setup
    hinge = plant.cart("agent3").hinge_qpos
    data.qpos[hinge] = -math.radians(25.0)
    assert _kinds(monitor.check(0.1, data)) == [("pendulum_limit", "agent3")]
    assert monitor.check(0.2, data) == []  # still past: not again
    data.qpos[hinge] = math.radians(19.0)
    assert _kinds(monitor.check(0.3, data)) == [("pendulum_limit_cleared", "agent3")]
    assert monitor.check(0.4, data) == []


def test_voltage_saturation_needs_the_configured_duration_and_rearms(setup):
    plant, data, monitor = setup
    actuator = plant.cart("agent2").actuator
    data.ctrl[actuator] = -10.0
    assert monitor.check(0.0, data) == [] and monitor.check(0.99, data) == []
    events = monitor.check(1.0, data)  # saturation_duration_s = 1 s
    assert _kinds(events) == [("voltage_saturation", "agent2")] and "since t = 0.000 s" in events[0].detail
    assert monitor.check(1.5, data) == []
    data.ctrl[actuator] = 9.9
    assert monitor.check(1.6, data) == []
    data.ctrl[actuator] = 10.0
    assert monitor.check(2.0, data) == [] and _kinds(monitor.check(3.0, data)) == [("voltage_saturation", "agent2")]


def test_a_stop_contact_starts_and_ends(setup):
    plant, data, monitor = setup
    slide = plant.cart("agent1").slide_qpos
    data.qpos[slide] = -0.2  # agent1 starts at -0.30 m: its body overlaps the left end stop (at -0.51 m)
    mujoco.mj_forward(plant.model, data)
    assert _kinds(monitor.check(0.1, data)) == [("stop_contact", "agent1")]
    assert monitor.check(0.2, data) == []
    data.qpos[slide] = 0.0
    mujoco.mj_forward(plant.model, data)
    assert _kinds(monitor.check(0.3, data)) == [("stop_contact_cleared", "agent1")]


def test_a_rising_mujoco_warning_counter_is_reported_by_name(setup):
    _, data, monitor = setup
    assert monitor.check(0.0, data) == []
    data.warning[int(mujoco.mjtWarning.mjWARN_BADQACC)].number = 2
    events = monitor.check(0.1, data)
    assert _kinds(events) == [("mujoco_warning", "")] and events[0].detail == "mjWARN_BADQACC (count 2)"
    assert monitor.check(0.2, data) == []


def test_a_non_finite_state_is_the_only_event(setup):
    plant, data, monitor = setup
    data.qpos[plant.cart("agent1").hinge_qpos] = 1.0  # would be a pendulum_limit too
    data.qvel[0] = np.nan
    assert _kinds(monitor.check(0.1, data)) == [("nonfinite", "")]
