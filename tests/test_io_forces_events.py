"""What the log says the plant applied (friction, cable) against closed forms, and its events."""

from __future__ import annotations

import json
import math
from types import SimpleNamespace

import mujoco
import numpy as np
import pytest
from mcap.reader import make_reader

from mjbench.io.forces import AppliedForces
from mjbench.adverse.monitors import Event
from mjbench.io.mcap_log import PENDULUM_LIMIT_RAD, McapSink
from mjbench.platform.builder import build_plant
from mjbench.scenario import load_scenario_text
from mjbench.sim.dispatcher import TickRecord
from mjbench.runner import RunContext, RunStatus
from mjbench.scenario.parts import plant_parts

NO_CABLE = "cable: {stiffness_n_per_m: 0.0, damping_n_s_per_m: 0.0, dry_friction_n: 0.0}"
NO_FRICTION = "friction: {coulomb_n: 0.0, static_n: 0.0}"


def one_cart(uncertainty: str, *, position_m: float = 0.0, track_length_m: float = 1.02):
    text = f"""
platform:
  track_length_m: {track_length_m}
  carts: [{{name: a, position_m: {position_m}, pendulum: none}}]
uncertainty:
""" + "".join(f"  {line}\n" for line in uncertainty.strip().splitlines())
    scenario = load_scenario_text(text)
    plant = build_plant(plant_parts(scenario))
    return scenario, plant, plant.carts[0]


def stribeck(v, f_c, f_s, v_s):
    return math.copysign(f_c + (f_s - f_c) * math.exp(-((v / v_s) ** 2)), v)


def test_friction_matches_the_stribeck_curve_and_balances_the_motor_in_steady_sliding():
    friction_yaml = "friction: {coulomb_n: 1.0, static_n: 1.4, stribeck_velocity_m_s: 0.01}"
    scenario, plant, cart = one_cart(friction_yaml + "\n" + NO_CABLE, track_length_m=20.0)
    model, forces = plant.model, AppliedForces(plant, scenario)
    motor = scenario.platform.motor.parameters()
    b_eq = scenario.platform.carts[0].cart_parameters().viscous_damping_n_s_per_m
    for volts in (1.5, 3.0, -2.0):
        data = plant.make_data()
        data.ctrl[cart.actuator] = volts
        for _ in range(1500):
            mujoco.mj_step(model, data)
        v = float(data.qvel[cart.slide_dof])
        friction, cable = forces.evaluate(data)
        assert cable[0] == 0.0
        # closed form of LuGre in steady sliding: the Stribeck curve, opposing the motion
        assert friction[0] == pytest.approx(-stribeck(v, 1.0, 1.4, 0.01), rel=1e-6), f"V = {volts}"
        # and the cart is in force balance: motor (b_u V - back-EMF) + friction - B_eq v = 0
        motor_force = motor.force_per_volt_n * volts - motor.back_emf_damping_n_s_per_m * v
        assert motor_force + friction[0] - b_eq * v == pytest.approx(0.0, abs=1e-5)


def test_forces_are_those_of_the_step_that_follows():
    """Evaluated mid-step (as in a sink), the forces equal what a full mj_forward gives; data is untouched."""
    from mjbench.scenario import load_scenario

    scenario = load_scenario("scenarios/paper.yaml")
    plant = build_plant(plant_parts(scenario))
    model, data = plant.model, plant.make_data()
    forces = AppliedForces(plant, scenario)
    for step in range(1500):
        data.ctrl[[c.actuator for c in plant.carts]] = [2.0 * math.sin(0.004 * step), -1.5, 0.8]
        mujoco.mj_step(model, data)
    before = data.qpos.copy(), data.act.copy(), data.actuator_force.copy()
    friction, cable = forces.evaluate(data)
    np.testing.assert_array_equal(data.qpos, before[0])
    np.testing.assert_array_equal(data.actuator_force, before[2])
    full = mujoco.MjData(model)
    mujoco.mj_copyData(full, model, data)
    mujoco.mj_forward(model, full)
    for k, c in enumerate(plant.carts):
        gear = model.actuator_gear[c.actuator, 0]
        assert gear * full.actuator_force[c.actuator] == pytest.approx(
            friction[k] + motor_electrical(scenario, full.ctrl[c.actuator], full.qvel[c.slide_dof]), rel=1e-12, abs=1e-12
        )
        t = c.cable_tendon
        passive = -0.5 * (full.ten_length[t] - model.tendon_lengthspring[t, 0]) - 0.2 * full.ten_velocity[t]
        rows = [i for i in range(full.nefc) if full.efc_type[i] == mujoco.mjtConstraint.mjCNSTR_FRICTION_TENDON and full.efc_id[i] == t]
        assert cable[k] == pytest.approx(passive + sum(full.efc_force[i] for i in rows), abs=1e-12)


def motor_electrical(scenario, volts, v):
    motor = scenario.platform.motor.parameters()
    return motor.force_per_volt_n * volts - motor.back_emf_damping_n_s_per_m * v


def test_cable_force_is_spring_damper_and_dry_drag():
    cable_yaml = "cable: {stiffness_n_per_m: 0.5, damping_n_s_per_m: 0.2, dry_friction_n: 0.1, neutral_position_m: 0.0}"
    scenario, plant, cart = one_cart(NO_FRICTION + "\n" + cable_yaml, position_m=0.1)
    model, forces = plant.model, AppliedForces(plant, scenario)
    # at rest 10 cm from the neutral point the spring pulls 0.05 N < 0.1 N: the dry drag holds it
    data = plant.make_data()
    for _ in range(500):
        mujoco.mj_step(model, data)
    _, cable = forces.evaluate(data)
    assert abs(data.qvel[cart.slide_dof]) < 1e-5 and abs(cable[0]) < 1e-4
    # driven along +x: F = -k (x - x_n) - b xdot - F_d sign(xdot)
    data.ctrl[cart.actuator] = 1.0
    for _ in range(400):
        mujoco.mj_step(model, data)
    x = 0.1 + data.qpos[cart.slide_qpos]
    v = data.qvel[cart.slide_dof]
    assert v > 0.05
    _, cable = forces.evaluate(data)
    assert cable[0] == pytest.approx(-0.5 * x - 0.2 * v - 0.1, rel=1e-3)


# --------------------------------------------------------------------------------------
# events


class FakeDispatcher:
    """What a sink reads from the network dispatcher, for a plant stepped by hand."""

    def __init__(self, names):
        self.names = names
        self.agents = [SimpleNamespace(W_hat=np.zeros((3, 1)), W_max=2.0, z=0.0, xr=np.zeros(2), zr=0.0) for _ in names]
        self.latest = TickRecord()

    def weight_norms(self):
        return np.zeros(len(self.names))

    def tick(self, data, t, on):
        self.latest = TickRecord(t, tuple(np.zeros(2) for _ in self.names), np.zeros(len(self.names)), 0.0, 0.0,
                                 data.ctrl.copy(), on)


def test_the_log_writes_the_events_it_is_given_and_detects_none(tmp_path):
    """Issue 22: each event has one detector (the run's watch, mjbench/stepping/watch.py); the
    log writes what it is given, once each, even where its rows show contacts, a pendulum past
    its limit and the adaptation switching on."""
    text = """
duration: 3.0
analysis: {window_start_s: 0.0}
platform:
  carts:
    - {name: a, position_m: -0.1, pendulum: long, initial_angle_rad: 0.05}
    - {name: b, position_m: 0.1, pendulum: none}
graph: {preset: none, edges: [[a, b]], leader_edges: [a]}
"""
    scenario = load_scenario_text(text).nominal()
    plant = build_plant(plant_parts(scenario))
    model, data = plant.model, plant.make_data()
    names = ("a", "b")
    a, b = (plant.cart(n).actuator for n in names)
    dispatcher = FakeDispatcher(names)
    path = tmp_path / "events.mcap"
    sink = McapSink(path)
    sink.start(RunContext(scenario, plant, names, {}, 10))
    touched = past_limit = False
    given = [Event(0.5, "adaptation_on", "", "from the schedule"), Event(2.9, "stop_contact", "b", "from the watch"),
             Event(2.9, "voltage_saturation", "a", "from the watch")]
    for step in range(3000):
        t = step * model.opt.timestep
        data.ctrl[[a, b]] = (4.0, -4.0) if t < 1.0 else (-4.0, 4.0)  # together, then apart: b into the right stop
        if step % 10 == 0:
            mujoco.mj_forward(model, data)
            touched |= data.ncon > 0
            past_limit |= abs(data.qpos[plant.cart("a").hinge_qpos]) > PENDULUM_LIMIT_RAD
            dispatcher.tick(data, t, on=t >= 0.5)
            sink.record(dispatcher, data)
        mujoco.mj_step(model, data)
    assert touched and past_limit  # the rows hold what the log used to detect
    for event in given:
        sink.event(event)
    sink.finish(RunStatus("completed", 3.0))
    with open(path, "rb") as stream:
        events = [json.loads(m.data) for _, _, m in make_reader(stream).iter_messages(topics=["/events"])]
    assert [(e["time_s"], e["kind"], e["agent"], e["detail"]) for e in events[:-1]] == [
        (e.time_s, e.kind, e.agent, e.detail) for e in given]
    assert (events[-1]["kind"], events[-1]["agent"]) == ("run_end", "")
