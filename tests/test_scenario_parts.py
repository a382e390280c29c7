"""A scenario resolved into the plain parts the platform and control layers take
(mjbench/scenario/parts.py): every dependent default resolved, per-cart overrides applied, the
nominal plant without uncertainty, and a plant built from parts written by hand (no schema)
the same model as from the scenario."""

import dataclasses
import math

import mujoco
import numpy as np
import pytest

from mjbench.control.network_setup import agent_setups
from mjbench.platform.builder import build_plant
from mjbench.platform.parameters import GRAVITY_M_S2, LONG_PENDULUM, MEDIUM_PENDULUM, CartParameters, MotorParameters
from mjbench.platform.parts import CableParts, CartParts, FrictionParts, PlantParts
from mjbench.scenario import load_scenario_text
from mjbench.scenario.parts import gain_settings, plant_parts, resolve, sensor_parts

TEXT = """
name: parts
uncertainty:
  friction: {coulomb_n: 1.2, static_n: 1.5, bristle_stiffness_n_per_m: 4.0e4}
  carts:
    agent2:
      friction: {coulomb_n: 0.5, static_n: 0.9, bristle_damping_n_s_per_m: 7.0}
      cable: {stiffness_n_per_m: 0.0, damping_n_s_per_m: 0.0, dry_friction_n: 0.0}
sensors: {cart_velocity_filter_cutoff_hz: 50.0}
"""


def test_defaults_that_depend_on_other_settings_are_resolved():
    scenario = load_scenario_text(TEXT)
    parts = plant_parts(scenario)
    one, two, three = parts.carts
    # the bristle damping default: critical for 1 kg, 2 sqrt(sigma_0 * 1 kg)
    assert one.friction.bristle_damping_n_s_per_m == 2.0 * math.sqrt(4.0e4)
    assert one.friction.coulomb_n == 1.2 and three.friction.static_n == 1.5
    # agent2's own friction (given damping) and its cable switched off
    assert two.friction == FrictionParts(0.5, 0.9, 0.01, 1e5, 7.0)
    assert two.cable is None and one.cable == CableParts(0.5, 0.2, 0.1, 0.0)
    assert [c.pendulum_kind for c in parts.carts] == ["long", "none", "medium"]
    assert one.pendulum == LONG_PENDULUM and two.pendulum is None and three.pendulum == MEDIUM_PENDULUM
    sensors = sensor_parts(scenario.sensors)
    assert (sensors.cart_cutoff_hz, sensors.pendulum_cutoff_hz) == (50.0, 10.0)
    assert sensors.cutoff_hz("cart") == 50.0 and sensors.cutoff_hz("pendulum") == 10.0
    with pytest.raises(ValueError, match="unknown sensor channel"):
        sensors.cutoff_hz("wheel")


def test_the_nominal_scenario_resolves_without_uncertainty():
    parts = plant_parts(load_scenario_text(TEXT).nominal())
    assert not parts.uncertain
    assert all(c.friction is None and c.cable is None for c in parts.carts)
    assert resolve(load_scenario_text(TEXT).nominal()).sensors.ideal


def test_a_plant_from_parts_written_by_hand_is_the_scenarios_plant():
    """No schema object on this path: the parts alone make the same compiled model."""
    scenario = load_scenario_text(TEXT)
    motor = MotorParameters()
    friction = FrictionParts(1.2, 1.5, 0.01, 4.0e4, 2.0 * math.sqrt(4.0e4))
    cable = CableParts(0.5, 0.2, 0.1, 0.0)
    by_hand = PlantParts(
        name="parts", track_length_m=1.02, motor=motor, timestep_s=0.001, integrator="implicitfast",
        gravity_m_s2=GRAVITY_M_S2, uncertain=True,
        carts=(
            CartParts("agent1", -0.30, CartParameters(), LONG_PENDULUM, "long", 0.0, friction, cable),
            CartParts("agent2", 0.0, CartParameters(), None, "none", 0.0, FrictionParts(0.5, 0.9, 0.01, 1e5, 7.0), None),
            CartParts("agent3", 0.30, CartParameters(), MEDIUM_PENDULUM, "medium", 0.0, friction, cable),
        ),
    )
    assert by_hand == plant_parts(scenario)
    a, b = build_plant(by_hand).model, build_plant(plant_parts(scenario)).model
    for field in ("actuator_dynprm", "actuator_gainprm", "tendon_stiffness", "tendon_frictionloss", "body_mass", "dof_damping"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
    data_a, data_b = mujoco.MjData(a), mujoco.MjData(b)
    for data in (data_a, data_b):
        data.ctrl[:] = [2.0, -1.0, 1.5]
        mujoco.mj_step(data.model, data, 200)
    np.testing.assert_array_equal(data_a.qpos, data_b.qpos)


def test_the_gains_come_from_the_settings_not_a_scenario():
    scenario = load_scenario_text(TEXT + "\ncontroller: {gains: lqr, lqr_integrator_weight: 400.0}\n")
    lqr = agent_setups(plant_parts(scenario), gain_settings(scenario))
    thesis = agent_setups(plant_parts(scenario), dataclasses.replace(gain_settings(scenario), source="thesis"))
    assert lqr["agent1"].gains.k1_row != thesis["agent1"].gains.k1_row
    heavier = dataclasses.replace(gain_settings(scenario), lqr_integrator_weight=1600.0)
    # a larger integrator weight gives a larger |K2| (LQR on the augmented system, eq. 2.10)
    assert abs(agent_setups(plant_parts(scenario), heavier)["agent2"].gains.k2) > abs(lqr["agent2"].gains.k2)
