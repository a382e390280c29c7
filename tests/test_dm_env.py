"""The dm_control interface (mjbench.envs): specs, determinism, accessors, sensors, timing, physics sign.

The invariants dm_control's own suite checks for every task (loads, spec conformance,
deterministic under a seed, finite values), plus: the environment's trajectory equals a
plain ``mj_step`` loop on the plant (the readable oracle), sensor readings equal an
independent encoder + filter applied to the true state, and the unforced nominal plant
falls the way the design model (eq. 2.22-2.24) says.
"""

from __future__ import annotations

import math
import unittest

import mujoco
import numpy as np
import pytest
from dm_control.rl import control
from dm_env import StepType, test_utils
from scipy.linalg import expm

from mjbench.envs import (
    NoPendulumError,
    PlatformPhysics,
    TrackingTask,
    UnknownCartError,
    episode_steps,
    load,
)
from mjbench.platform.builder import build_plant
from mjbench.platform.design_model import design_model
from mjbench.platform.sensors import DerivativeFilter, SecondOrderDerivativeFilter, quantize
from mjbench.scenario import Scenario, load_scenario_text
from mjbench.scenario.schema import ControlTiming
from mjbench.sim.leader import Leader
from mjbench.scenario.parts import plant_parts


def scenario_text(extra: str = "", *, angle: float = 0.0) -> Scenario:
    """The default three carts (long, bare, medium), a short run, and ``extra`` YAML."""
    return load_scenario_text(
        f"""
duration: 0.5
analysis: {{window_start_s: 0.0}}
platform:
  carts:
    - {{name: agent1, position_m: -0.30, pendulum: long, initial_angle_rad: {angle}}}
    - {{name: agent2, position_m: 0.0, pendulum: none}}
    - {{name: agent3, position_m: 0.30, pendulum: medium, initial_angle_rad: {angle}}}
{extra}
"""
    )


def random_actions(env, n: int, seed: int = 7) -> np.ndarray:
    """(n, N) voltages drawn uniformly inside the action spec."""
    spec = env.action_spec()
    rng = np.random.default_rng(seed)
    return rng.uniform(spec.minimum, spec.maximum, size=(n,) + spec.shape)


# -- spec conformance --------------------------------------------------------------------


class TestEnvironmentConformsToDmEnv(test_utils.EnvironmentTestMixin, unittest.TestCase):
    """dm_env's own checks: reset/step types, every TimeStep conforms to the specs, LAST then FIRST."""

    def make_object_under_test(self):
        # 10 control steps per episode, so the 20-action sequence crosses an episode end
        return load(Scenario(), time_limit=0.01, random=3)

    def make_action_sequence(self):
        yield from random_actions(self.environment, 20)


def test_observations_match_the_spec_and_are_finite_under_random_actions():
    env = load(Scenario(), time_limit=0.05, random=1)
    observation_spec = env.observation_spec()
    action_spec = env.action_spec()
    assert action_spec.shape == (3,) and action_spec.dtype == np.float64
    assert action_spec.name.split("\t") == ["agent1", "agent2", "agent3"]
    np.testing.assert_array_equal(action_spec.maximum, [10.0] * 3)
    np.testing.assert_array_equal(action_spec.minimum, [-10.0] * 3)
    # bare cart: no pendulum keys
    assert "agent2/pendulum_angle" not in observation_spec
    assert list(observation_spec)[-1] == "leader_output"
    timestep = env.reset()
    steps = 0
    for action in random_actions(env, 60):
        assert list(timestep.observation) == list(observation_spec)
        for key, spec in observation_spec.items():
            value = timestep.observation[key]
            spec.validate(value)
            assert value.dtype == spec.dtype and value.shape == spec.shape
            assert np.all(np.isfinite(value)), key
        if timestep.last():
            break
        timestep = env.step(action)
        steps += 1
        assert math.isfinite(timestep.reward) and timestep.reward <= 0.0
    assert steps == 50 and timestep.last() and timestep.discount == 1.0


def test_flat_observation_concatenates_in_spec_order():
    env = load(Scenario(), time_limit=0.01, environment_kwargs={"flat_observation": True})
    flat = env.reset().observation["observations"]
    assert flat.shape == (11,)  # 4 + 2 + 4 state readings + y0


def test_action_outside_the_range_is_clipped_and_a_wrong_shape_refused():
    env = load(Scenario(), time_limit=0.01)
    env.reset()
    env.step(np.array([12.0, -30.0, 3.0]))
    assert [env.physics.voltage(n) for n in ("agent1", "agent2", "agent3")] == [10.0, -10.0, 3.0]
    with pytest.raises(ValueError, match=r"shape \(3,\)"):
        env.step(np.zeros(2))


# -- determinism -------------------------------------------------------------------------


def test_same_seed_gives_identical_observations_after_200_steps():
    envs = [load(Scenario(), time_limit=1.0, random=42) for _ in range(2)]
    actions = random_actions(envs[0], 200)
    timesteps = [env.reset() for env in envs]
    for action in actions:
        timesteps = [env.step(action) for env in envs]
    first, second = (t.observation for t in timesteps)
    for key in first:
        np.testing.assert_array_equal(first[key], second[key], err_msg=key)
    assert timesteps[0].reward == timesteps[1].reward
    np.testing.assert_array_equal(envs[0].physics.data.qpos, envs[1].physics.data.qpos)


def test_seed_perturbs_initial_angles_and_none_starts_exactly_at_the_keyframe():
    scenario = scenario_text(angle=0.02)
    exact = load(scenario, random=None)
    exact.reset()
    assert exact.physics.pendulum_angle("agent1") == 0.02
    assert exact.physics.pendulum_angle("agent3") == 0.02
    angles = {}
    for seed in (0, 1):
        env = load(scenario, random=seed)
        env.reset()
        angles[seed] = [env.physics.pendulum_angle(n) for n in ("agent1", "agent3")]
        for angle in angles[seed]:
            assert 0.02 - 0.01 <= angle <= 0.02 + 0.01 and angle != 0.02
    assert angles[0] != angles[1]
    # a later episode draws a fresh perturbation from the same stream
    env = load(scenario, random=0)
    env.reset()
    again = env.reset()
    assert [env.physics.pendulum_angle(n) for n in ("agent1", "agent3")] != angles[0]
    assert again.step_type is StepType.FIRST


# -- physics accessors -------------------------------------------------------------------


def test_accessors_equal_the_raw_state_of_the_plant():
    scenario = Scenario()
    plant = build_plant(plant_parts(scenario))
    env = load(scenario, random=5)
    env.reset()
    for action in random_actions(env, 30):
        env.step(action)
    physics, data = env.physics, env.physics.data
    assert isinstance(physics, PlatformPhysics)
    assert physics.cart_names() == ("agent1", "agent2", "agent3")
    for cart in plant.carts:
        assert physics.cart_position(cart.name) == data.qpos[cart.slide_qpos]
        assert physics.cart_velocity(cart.name) == data.qvel[cart.slide_dof]
        assert physics.voltage(cart.name) == data.ctrl[cart.actuator]
        assert physics.has_pendulum(cart.name) == cart.has_pendulum
        if cart.has_pendulum:
            assert physics.pendulum_angle(cart.name) == data.qpos[cart.hinge_qpos]
            assert physics.pendulum_angular_velocity(cart.name) == data.qvel[cart.hinge_dof]
    assert physics.cart_position("agent1") != 0.0  # it moved: the check is not trivially 0 == 0


def test_bare_cart_and_unknown_cart_raise_clear_key_errors():
    env = load(Scenario(), time_limit=0.01)
    env.reset()
    with pytest.raises(NoPendulumError, match=r"'agent2' is a bare cart.*\['agent1', 'agent3'\]"):
        env.physics.pendulum_angle("agent2")
    with pytest.raises(KeyError):
        env.physics.pendulum_angular_velocity("agent2")
    with pytest.raises(UnknownCartError, match=r"no cart named 'agent9'; the carts are"):
        env.physics.cart_position("agent9")
    with pytest.raises(KeyError):
        env.physics.voltage("agent9")


def test_environment_steps_bit_for_bit_like_a_plain_mj_step_loop():
    """The oracle: ctrl = action held for n_sub_steps plain mj_step calls on the builder's plant."""
    scenario = Scenario(control=ControlTiming(period_s=0.002))  # 2 substeps; friction and cable on
    env = load(scenario)
    plant = build_plant(plant_parts(scenario))
    data = plant.make_data()
    env.reset()
    for action in random_actions(env, 100):
        env.step(action)
        for cart, volts in zip(plant.carts, action):
            data.ctrl[cart.actuator] = volts
        mujoco.mj_step(plant.model, data, nstep=scenario.control_substeps)
    np.testing.assert_array_equal(env.physics.data.qpos, data.qpos)
    np.testing.assert_array_equal(env.physics.data.qvel, data.qvel)
    np.testing.assert_array_equal(env.physics.data.act, data.act)
    assert env.physics.data.time == pytest.approx(0.2, abs=1e-12)


# -- the unforced nominal plant against the design model ---------------------------------


@pytest.mark.parametrize("theta0", [0.01, -0.01])
def test_zero_voltage_pendulum_falls_the_way_the_design_model_says(theta0):
    """Nominal plant (eq. 2.22-2.24), u = 0, theta(0) = theta0: x(t) = expm(A t) x(0) to first order.

    With theta > 0 and no input the design model has theta'' = A[3,1] theta > 0, so theta grows,
    and x'' = A[2,1] theta > 0 pushes the cart towards +x; the simulated plant must agree in sign
    and, while the angle is small, in value.
    """
    scenario = scenario_text(angle=theta0).nominal()
    env = load(scenario)
    env.reset()
    steps = 300
    angles = []
    for _ in range(steps):
        env.step(np.zeros(3))
        angles.append(env.physics.pendulum_angle("agent1"))
    t = steps * scenario.control.period_s
    motor = scenario.platform.motor.parameters()
    for name in ("agent1", "agent3"):
        cart = next(c for c in scenario.platform.carts if c.name == name)
        model = design_model(cart.cart_parameters(), motor, cart.pendulum_parameters(), scenario.physics.gravity_m_s2)
        assert model.A[3, 1] > 0 and model.A[2, 1] > 0  # the sign the check relies on
        x, theta, _, _ = expm(model.A * t) @ np.array([0.0, theta0, 0.0, 0.0])
        sim_theta = env.physics.pendulum_angle(name)
        sim_x = env.physics.cart_position(name)
        assert np.sign(sim_theta) == np.sign(theta0) and abs(sim_theta) > 2 * abs(theta0)
        assert np.sign(sim_x) == np.sign(theta0)
        assert sim_theta == pytest.approx(theta, rel=2e-2)
        assert sim_x == pytest.approx(x, rel=5e-2)
    # the observation carries the exact state with ideal sensors
    observation = env.task.get_observation(env.physics)
    assert observation["agent1/pendulum_angle"][0] == env.physics.pendulum_angle("agent1")
    assert observation["agent1/cart_velocity"][0] == env.physics.cart_velocity("agent1")
    assert np.all(np.diff(np.abs(angles)) > 0)  # monotonic fall
    assert env.physics.cart_position("agent2") == 0.0  # the bare cart stays put


# -- sensors -----------------------------------------------------------------------------


@pytest.mark.parametrize(
    "filter_yaml",
    [
        "",  # the default: Quanser's 2nd-order 10 Hz filter on every channel
        "sensors: {cart_velocity_filter_cutoff_hz: 50.0, pendulum_velocity_filter_cutoff_hz: 10.0}",
        "sensors: {velocity_filter_order: 1, cart_velocity_filter_cutoff_hz: 50.0, pendulum_velocity_filter_cutoff_hz: 20.0}",
    ],
    ids=["default", "2nd_order_cart_50_pendulum_10", "1st_order_cart_50_pendulum_20"],
)
def test_readings_are_whole_encoder_counts_and_filtered_velocities(filter_yaml):
    """Not ideal: positions are whole counts; velocities equal an independent derivative filter
    (each channel at its own cutoff) fed once per control step with the quantized true positions."""
    scenario = scenario_text(filter_yaml, angle=0.03)
    sensors = scenario.sensors
    assert not sensors.ideal
    env = load(scenario)
    timestep = env.reset()
    cutoffs = [sensors.cart_velocity_filter_cutoff_hz or sensors.velocity_filter_cutoff_hz,
               sensors.pendulum_velocity_filter_cutoff_hz or sensors.velocity_filter_cutoff_hz]
    if sensors.velocity_filter_order == 2:
        reference = SecondOrderDerivativeFilter(cutoffs, sensors.velocity_filter_damping, scenario.control.period_s, 2)
    else:
        reference = DerivativeFilter(cutoffs, scenario.control.period_s, 2)
    resolution = np.array([sensors.cart_encoder_m_per_count, sensors.pendulum_encoder_rad_per_count])

    def true_positions():
        return np.array([env.physics.cart_position("agent1"), env.physics.pendulum_angle("agent1")])

    reference.reset(quantize(true_positions(), resolution))
    moved = False
    for action in random_actions(env, 100):
        timestep = env.step(action)
        observation = timestep.observation
        for name in ("agent1", "agent2", "agent3"):
            counts = observation[f"{name}/cart_position"][0] / sensors.cart_encoder_m_per_count
            assert abs(counts - round(counts)) < 1e-6, name
        for name in ("agent1", "agent3"):
            counts = observation[f"{name}/pendulum_angle"][0] / sensors.pendulum_encoder_rad_per_count
            assert abs(counts - round(counts)) < 1e-6, name
        expected = reference.update(quantize(true_positions(), resolution))
        assert observation["agent1/cart_velocity"][0] == expected[0]
        assert observation["agent1/pendulum_angular_velocity"][0] == expected[1]
        moved |= observation["agent1/cart_position"][0] != 0.0
        assert abs(observation["agent1/cart_position"][0] - env.physics.cart_position("agent1")) <= (
            0.5 * sensors.cart_encoder_m_per_count + 1e-15
        )
    assert moved
    # reading the observation again does not advance the filters
    again = env.task.get_observation(env.physics)
    for key in again:
        np.testing.assert_array_equal(again[key], timestep.observation[key])


# -- leader and reward -------------------------------------------------------------------


def test_leader_output_and_reward():
    """y0 follows eq. 2.25 once per control step; r = -sum (y_i - y0)^2 - 0.1 sum wrap(theta_i)^2."""
    scenario = scenario_text(
        "leader: {command: {kind: constant, amplitude_m: 0.1}}", angle=0.05
    ).nominal()
    env = load(scenario)
    env.reset()
    leader = Leader(scenario.leader, scenario.control.period_s)
    for k, action in enumerate(random_actions(env, 50)):
        timestep = env.step(action)
        leader.advance(k * scenario.control.period_s)
        y0 = timestep.observation["leader_output"][0]
        assert y0 == leader.output_m
        physics = env.physics
        expected = -sum((physics.cart_position(n) - y0) ** 2 for n in ("agent1", "agent2", "agent3"))
        expected -= 0.1 * (physics.pendulum_angle("agent1") ** 2 + physics.pendulum_angle("agent3") ** 2)
        assert timestep.reward == pytest.approx(expected, rel=1e-12)
    assert y0 == pytest.approx(0.1 * (1 - math.exp(-50 * scenario.control.period_s)), rel=1e-12)


def test_reward_angle_penalty_wraps_a_full_turn():
    task = TrackingTask(Scenario(), angle_penalty_m2_per_rad2=1.0)
    env = control.Environment(PlatformPhysics.from_xml_string(build_plant(plant_parts(Scenario())).to_xml()), task)
    env.reset()
    env.physics.named.data.qpos["agent1/hinge"] = 2 * math.pi + 0.1
    assert task.get_reward(env.physics) == pytest.approx(-(0.1**2), rel=1e-9)


# -- control and physics timesteps -------------------------------------------------------


def test_control_timestep_and_substeps_follow_the_scenario():
    scenario = Scenario(control=ControlTiming(period_s=0.005))
    env = load(scenario, time_limit=0.1)
    assert env.physics.timestep() == scenario.physics.timestep_s
    assert env.control_timestep() == pytest.approx(0.005, rel=1e-12)
    assert round(env.control_timestep() / env.physics.timestep()) == scenario.control_substeps == 5
    timestep, steps = env.reset(), 0
    while not timestep.last():
        timestep = env.step(np.zeros(3))
        steps += 1
    assert steps == 20
    assert env.physics.data.time == pytest.approx(0.1, abs=1e-12)


def test_episode_length_has_no_floating_point_extra_step():
    """A limit computed as 1001 * 0.001 s is 1.0010000000000001 s, and 1.0010000000000001 / 0.001 =
    1001.0000000000001: dm_control's own step_count >= time_limit / T would run 1002 steps."""
    time_limit = 1001 * 0.001
    assert time_limit / 0.001 > 1001
    assert episode_steps(time_limit, 0.001) == 1001
    assert episode_steps(0.0105, 0.001) == 11  # not a multiple: rounded up
    env = load(Scenario(), time_limit=time_limit)
    timestep, steps = env.reset(), 0
    while not timestep.last():
        timestep = env.step(np.zeros(3))
        steps += 1
    assert steps == 1001


def test_default_time_limit_is_the_scenario_duration():
    scenario = scenario_text().model_copy(update={"duration": 0.03})
    env = load(scenario)
    timestep, steps = env.reset(), 0
    while not timestep.last():
        timestep = env.step(np.zeros(3))
        steps += 1
    assert steps == 30


@pytest.mark.parametrize("period_s", [0.0015, 0.0005])
def test_control_timestep_not_a_multiple_is_refused_before_any_environment_is_built(period_s, monkeypatch):
    with pytest.raises(ValueError, match="whole multiple"):
        Scenario(control=ControlTiming(period_s=period_s))
    # bypass the scenario's validation, as model_copy(update=...) does: load must still refuse
    broken = Scenario().model_copy(update={"control": ControlTiming.model_construct(period_s=period_s)})
    built = []
    original = control.Environment.__init__

    def record(self, *args, **kwargs):
        built.append(kwargs)
        original(self, *args, **kwargs)

    monkeypatch.setattr(control.Environment, "__init__", record)
    with pytest.raises(ValueError, match=r"control.period_s \(.*\) must be a whole multiple .*physics.timestep_s"):
        load(broken)
    assert built == []
    load(Scenario(), time_limit=0.01)  # the recorder works: a good scenario builds one
    assert len(built) == 1 and "n_sub_steps" not in built[0]


def test_n_sub_steps_cannot_be_overridden():
    with pytest.raises(ValueError, match="Both n_sub_steps and control_timestep"):
        load(Scenario(), time_limit=0.01, environment_kwargs={"n_sub_steps": 3})


def test_bad_arguments_are_refused_with_their_name():
    with pytest.raises(ValueError, match="time_limit"):
        load(Scenario(), time_limit=0.0)
    with pytest.raises(TypeError, match="random"):
        TrackingTask(Scenario(), random="seed")
    with pytest.raises(ValueError, match="angle_perturbation_rad"):
        TrackingTask(Scenario(), angle_perturbation_rad=-1.0)


def test_a_scenario_behind_the_safety_filter_is_refused_not_run_without_it():
    from mjbench.errors import MjbenchInputError

    with pytest.raises(MjbenchInputError, match="runs no safety filter.*parallel_env"):
        load(scenario_text("safety: {filter: {kind: cbf}}"))
