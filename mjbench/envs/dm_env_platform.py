"""A dm_control environment of the true plant, for your own controllers and learning agents.

The usual dm_control split (suite/cartpole.py):

* :class:`PlatformPhysics`: the plant's MJCF (``Plant.to_xml()``) with named accessors
  (``cart_position('agent1')`` reads ``named.data.qpos['agent1/slide']``);
* :class:`TrackingTask`: reset to the keyframe ``initial``, volts in, hardware-like sensor
  readings out, reward for following the leader;
* :func:`load`: the three-line factory, ``control_timestep = scenario.control.period_s``.

One control step (``env.step(action)``), of period T = ``scenario.control.period_s``:

1. ``before_step``: the action (V, one entry per agent in scenario order) is clipped to the
   motor's +/- ``voltage_limit_v`` and written to the ``NAME/motor`` actuators; the leader
   advances from kT to (k + 1) T (thesis eq. 2.25, exact for the held command);
2. MuJoCo runs ``scenario.control_substeps`` physics steps with that voltage held (a ZOH, as
   the DAC of the hardware);
3. ``after_step``: the sensors sample the new state once (encoders, derivative filters);
4. ``get_observation`` / ``get_reward`` read the readings and the true state at (k + 1) T.

Example::

    env = load(scenario, random=0)
    timestep = env.reset()
    while not timestep.last():
        timestep = env.step(policy(timestep.observation))

Unlike the dm_control suite, ``random=None`` means *no* perturbation: the episode starts
exactly at the scenario's initial state, as in the thesis. Pass a seed (or a
``np.random.RandomState``) for randomized initial pendulum angles. An int seed draws through
the one seed rule (:mod:`mjbench.scenario.seeding`): the first episode starts at the angles of
``with_seed(scenario, seed, angle_perturbation_rad)`` (those of a suite run or a batch run with
that seed and jitter), and each later episode takes the next draws of the same
``numpy.random.default_rng(seed)``. (dm_control's ``reset()`` takes no seed; the seed is the
task's, given to :func:`load`.) A ``RandomState`` keeps dm_control's convention: each episode
draws ``random.uniform`` once per pendulum cart.
"""

from __future__ import annotations

import collections
import math

import mujoco
import numpy as np
from dm_control import mujoco as dm_mujoco
from dm_control.rl import control
from dm_env import specs

from mjbench.platform.builder import build_plant
from mjbench.platform.sensors import DerivativeFilter, SecondOrderDerivativeFilter, quantize
from mjbench.platform.sensors import velocity_filter as make_velocity_filter
from mjbench.scenario.parts import plant_parts, sensor_parts
from mjbench.scenario.schema import Scenario
from mjbench.scenario.seeding import start_angle_offsets
from mjbench.sim.leader import Leader

INITIAL_KEYFRAME = "initial"
"""Name of the keyframe with the scenario's initial state (written by ``build_plant``)."""

DEFAULT_ANGLE_PERTURBATION_RAD = 0.01
"""Half-width of the uniform initial pendulum-angle perturbation when a seed is given (rad)."""

DEFAULT_ANGLE_PENALTY_M2_PER_RAD2 = 0.1
"""Weight of the squared pendulum angle in the reward (m^2 / rad^2)."""

LEADER_OUTPUT_KEY = "leader_output"


class UnknownCartError(KeyError):
    """A cart name that the model does not have."""

    def __str__(self) -> str:  # KeyError would quote the whole message
        return str(self.args[0])


class NoPendulumError(KeyError):
    """A pendulum reading asked of a bare cart (e.g. the thesis' agent 2)."""

    def __str__(self) -> str:
        return str(self.args[0])


class PlatformPhysics(dm_mujoco.Physics):
    """The plant with named accessors; build it with ``PlatformPhysics.from_xml_string(plant.to_xml())``.

    Every accessor takes the cart's (agent's) name and returns a float in SI units. Positions
    are true displacements from the cart's start (the slide joint's zero is the start point);
    pendulum angles are 0 upright, positive tilting the rod towards -x (the thesis' sign).
    """

    def cart_names(self) -> tuple[str, ...]:
        """The carts, in model (= scenario) order: every actuator named ``NAME/motor``."""
        names = (self.model.id2name(i, "actuator") for i in range(self.model.nu))
        return tuple(n[: -len("/motor")] for n in names if n.endswith("/motor"))

    def has_pendulum(self, name: str) -> bool:
        """Whether cart ``name`` carries a pendulum (has a ``NAME/hinge`` joint)."""
        self._check_cart(name)
        return mujoco.mj_name2id(self.model.ptr, mujoco.mjtObj.mjOBJ_JOINT, f"{name}/hinge") >= 0

    def cart_position(self, name: str) -> float:
        """y_i: the cart's displacement from its start position (m)."""
        return float(self._named_joint(self.named.data.qpos, name, "slide"))

    def cart_velocity(self, name: str) -> float:
        """The cart's velocity along the track (m/s)."""
        return float(self._named_joint(self.named.data.qvel, name, "slide"))

    def pendulum_angle(self, name: str) -> float:
        """theta_i (rad), 0 upright, unwrapped (a full turn reads 2 pi). Bare cart: NoPendulumError."""
        return float(self._named_joint(self.named.data.qpos, name, "hinge"))

    def pendulum_angular_velocity(self, name: str) -> float:
        """d theta_i / dt (rad/s). Bare cart: NoPendulumError."""
        return float(self._named_joint(self.named.data.qvel, name, "hinge"))

    def voltage(self, name: str) -> float:
        """u_i: the motor voltage applied now (V), ``ctrl`` of actuator ``NAME/motor``."""
        try:
            return float(np.ravel(self.named.data.ctrl[f"{name}/motor"])[0])
        except KeyError:
            self._check_cart(name)
            raise

    def _named_joint(self, indexer, name: str, part: str) -> float:
        try:
            return np.ravel(indexer[f"{name}/{part}"])[0]
        except KeyError:
            self._check_cart(name)
            if part == "hinge":
                with_pendulum = [c for c in self.cart_names() if self.has_pendulum(c)]
                raise NoPendulumError(
                    f"cart {name!r} is a bare cart and has no pendulum angle; carts with a pendulum are "
                    f"{with_pendulum} (check physics.has_pendulum(name) first)"
                ) from None
            raise

    def _check_cart(self, name: str) -> None:
        carts = self.cart_names()
        if name not in carts:
            raise UnknownCartError(f"no cart named {name!r}; the carts are {list(carts)}")


class TrackingTask(control.Task):
    """Follow the leader y0 with every cart while keeping the pendulums upright.

    Observation (an OrderedDict of float64 arrays of shape (1,), in scenario order of agents):

    * ``NAME/cart_position`` (m), ``NAME/cart_velocity`` (m/s) for every agent, and
      ``NAME/pendulum_angle`` (rad), ``NAME/pendulum_angular_velocity`` (rad/s) for carts
      with a pendulum: the readings of the hardware's sensors (:mod:`mjbench.platform.sensors`).
      Positions are encoder readings, whole counts of ``scenario.sensors.cart_encoder_m_per_count``
      (resp. ``pendulum_encoder_rad_per_count``, zero count = upright); velocities are the
      Tustin derivative filter w_c s / (s + w_c) of the quantized positions, sampled once per
      control step and started at rest. With ``scenario.sensors.ideal`` the exact MuJoCo
      positions and velocities pass through instead.
    * ``leader_output``: the leader's output y0 (m). Every agent sees it here, for
      convenience; in the thesis only the leader's out-neighbours (``graph.leader_edges``, or
      agent 1 with the chain and ring presets) receive y0, the others only their neighbours'
      signals. A distributed controller should use it only for those agents.

    Action: motor voltages (V), shape (N,), one per agent in scenario order, bounded by
    +/- ``platform.motor.voltage_limit_v``; values outside are clipped before they reach MuJoCo.

    Reward, from the true state (not the sensor readings) at the end of the step:

    .. math::

        r = -\\sum_i (y_i - y_0)^2 - \\lambda \\sum_{i \\in P} \\mathrm{wrap}(\\theta_i)^2

    with y_i the cart displacement (m), y0 the leader output (the tracking error e_i of the
    thesis Sec. 2.4), P the carts with a pendulum, wrap() the angle to the nearest upright in
    [-pi, pi) (so a fallen, spinning pendulum costs at most lambda pi^2) and
    lambda = ``angle_penalty_m2_per_rad2`` (default 0.1 m^2/rad^2: a 0.1 rad tilt costs as
    much as a 3 cm tracking error). The episode never terminates early; dm_control ends it
    at the time limit with discount 1.

    Args:
        scenario: the scenario the plant was built from (carts, sensors, leader, timing).
        random: None for the exact initial state of the scenario (no perturbation), or an int
            seed / ``np.random.RandomState``: each episode then adds an independent uniform
            perturbation in [-``angle_perturbation_rad``, +``angle_perturbation_rad``] to
            every pendulum's initial angle (an int seed: by the one seed rule, the first
            episode at the angles of ``mjbench.scenario.seeding.with_seed``; module docstring).
        angle_perturbation_rad: half-width of that perturbation (rad).
        angle_penalty_m2_per_rad2: lambda of the reward (m^2/rad^2).
    """

    def __init__(
        self,
        scenario: Scenario,
        *,
        random: int | np.random.RandomState | None = None,
        angle_perturbation_rad: float = DEFAULT_ANGLE_PERTURBATION_RAD,
        angle_penalty_m2_per_rad2: float = DEFAULT_ANGLE_PENALTY_M2_PER_RAD2,
    ):
        if not (math.isfinite(angle_perturbation_rad) and angle_perturbation_rad >= 0.0):
            raise ValueError(f"angle_perturbation_rad must be finite and >= 0, got {angle_perturbation_rad}")
        if not (math.isfinite(angle_penalty_m2_per_rad2) and angle_penalty_m2_per_rad2 >= 0.0):
            raise ValueError(f"angle_penalty_m2_per_rad2 must be finite and >= 0, got {angle_penalty_m2_per_rad2}")
        if random is None or isinstance(random, np.random.RandomState):
            self._random = random
        elif isinstance(random, (int, np.integer)) and not isinstance(random, bool):
            self._random = np.random.default_rng(int(random))  # the seed rule's generator
        else:
            raise TypeError(f"random must be None, an int seed or a np.random.RandomState, got {type(random).__name__}")
        self._scenario = scenario
        self._agents = tuple(cart.name for cart in scenario.platform.carts)
        self._pendulum_agents = tuple(c.name for c in scenario.platform.carts if c.pendulum_parameters() is not None)
        self._voltage_limit_v = scenario.platform.motor.voltage_limit_v
        self._angle_perturbation_rad = angle_perturbation_rad
        self._angle_penalty = angle_penalty_m2_per_rad2
        self._leader = Leader(scenario.leader, scenario.control.period_s)
        self._control_step = 0
        self._velocity_filters: dict[str, DerivativeFilter | SecondOrderDerivativeFilter] = {}
        self._filtered_velocities: dict[str, np.ndarray] = {}

    @property
    def agent_names(self) -> tuple[str, ...]:
        """The agents, in the order of the action's entries."""
        return self._agents

    @property
    def random(self) -> np.random.Generator | np.random.RandomState | None:
        """The task's random stream (a ``Generator`` for an int seed, the ``RandomState`` given),
        or None when episodes start exactly at the initial state."""
        return self._random

    @property
    def leader(self) -> Leader:
        """The leader of the current episode (``leader.output_m`` is y0 now)."""
        return self._leader

    # -- dm_control Task API ------------------------------------------------------------

    def initialize_episode(self, physics: PlatformPhysics) -> None:
        """Reset to keyframe ``initial`` (plus the seeded angle perturbation), the leader and the sensors."""
        key = mujoco.mj_name2id(physics.model.ptr, mujoco.mjtObj.mjOBJ_KEY, INITIAL_KEYFRAME)
        if key < 0:
            raise ValueError(
                f"the model has no keyframe {INITIAL_KEYFRAME!r}; build the physics from "
                "mjbench.platform.builder.build_plant(mjbench.scenario.parts.plant_parts(scenario)).to_xml()"
            )
        physics.reset(keyframe_id=key)
        jitter = self._angle_perturbation_rad
        if isinstance(self._random, np.random.Generator):  # the seed rule: one draw per cart, bare carts too
            for name, offset in zip(self._agents, start_angle_offsets(self._random, len(self._agents), jitter)):
                if name in self._pendulum_agents:
                    physics.named.data.qpos[f"{name}/hinge"] += offset
        elif self._random is not None and jitter > 0.0:  # a RandomState of the caller: per pendulum cart
            for name in self._pendulum_agents:
                physics.named.data.qpos[f"{name}/hinge"] += self._random.uniform(-jitter, jitter)
        self._leader = Leader(self._scenario.leader, self._scenario.control.period_s)
        self._control_step = 0
        sensors = sensor_parts(self._scenario.sensors)
        self._velocity_filters = {}
        self._filtered_velocities = {}
        for name in self._agents:
            positions = self._measured_positions(physics, name)
            channels = ("cart", "pendulum")[: positions.size]  # the order of _measured_positions
            velocity_filter = make_velocity_filter(sensors, self._scenario.control.period_s, channels)
            velocity_filter.reset(positions)
            self._velocity_filters[name] = velocity_filter
            self._filtered_velocities[name] = np.zeros(positions.size)

    def before_step(self, action, physics: PlatformPhysics) -> None:
        """Write the voltages (clipped to the motor's range) and advance the leader by one period."""
        volts = np.asarray(action, dtype=np.float64)
        if volts.shape != (len(self._agents),):
            raise ValueError(
                f"action must have shape ({len(self._agents)},), one voltage per agent {list(self._agents)}, "
                f"got shape {volts.shape}"
            )
        if not np.all(np.isfinite(volts)):
            raise ValueError(f"action must be finite volts, got {volts.tolist()}")
        volts = np.clip(volts, -self._voltage_limit_v, self._voltage_limit_v)
        physics.named.data.ctrl[[f"{name}/motor" for name in self._agents]] = volts
        self._leader.advance(self._control_step * self._scenario.control.period_s)

    def after_step(self, physics: PlatformPhysics) -> None:
        """Sample the sensors once at the end of the control step (feeds the derivative filters)."""
        self._control_step += 1
        for name in self._agents:
            positions = self._measured_positions(physics, name)
            self._filtered_velocities[name] = self._velocity_filters[name].update(positions)

    def action_spec(self, physics: PlatformPhysics) -> specs.BoundedArray:
        """Motor voltages (V), shape (N,); the spec's name lists the agents, tab-separated, in order."""
        n = len(self._agents)
        return specs.BoundedArray(
            shape=(n,),
            dtype=np.float64,
            minimum=np.full(n, -self._voltage_limit_v),
            maximum=np.full(n, self._voltage_limit_v),
            name="\t".join(self._agents),
        )

    def observation_spec(self, physics: PlatformPhysics) -> collections.OrderedDict:
        """One float64 array of shape (1,) per key of :meth:`get_observation`."""
        return collections.OrderedDict(
            (key, specs.Array(shape=(1,), dtype=np.float64, name=key)) for key in self._observation_keys()
        )

    def get_observation(self, physics: PlatformPhysics) -> collections.OrderedDict:
        """The sensor readings of every agent now, and the leader output (see the class docstring)."""
        observation = collections.OrderedDict()
        ideal = self._scenario.sensors.ideal
        for name in self._agents:
            positions = self._measured_positions(physics, name)
            if ideal:
                velocities = self._exact_velocities(physics, name)
            else:
                velocities = self._filtered_velocities[name]
            observation[f"{name}/cart_position"] = positions[:1].copy()
            observation[f"{name}/cart_velocity"] = velocities[:1].copy()
            if name in self._pendulum_agents:
                observation[f"{name}/pendulum_angle"] = positions[1:].copy()
                observation[f"{name}/pendulum_angular_velocity"] = velocities[1:].copy()
        observation[LEADER_OUTPUT_KEY] = np.array([self._leader.output_m])
        return observation

    def get_reward(self, physics: PlatformPhysics) -> float:
        """-sum_i (y_i - y0)^2 - lambda sum_i wrap(theta_i)^2, from the true state (class docstring)."""
        y0 = self._leader.output_m
        tracking = sum((physics.cart_position(name) - y0) ** 2 for name in self._agents)
        tilt = sum(_wrap_angle(physics.pendulum_angle(name)) ** 2 for name in self._pendulum_agents)
        return float(-tracking - self._angle_penalty * tilt)

    # -- sensors ------------------------------------------------------------------------

    def _observation_keys(self) -> list[str]:
        keys = []
        for name in self._agents:
            keys += [f"{name}/cart_position", f"{name}/cart_velocity"]
            if name in self._pendulum_agents:
                keys += [f"{name}/pendulum_angle", f"{name}/pendulum_angular_velocity"]
        return keys + [LEADER_OUTPUT_KEY]

    def _measured_positions(self, physics: PlatformPhysics, name: str) -> np.ndarray:
        """[cart position, pendulum angle] (or [cart position]) as the encoders read them, shape (1,) or (2,)."""
        exact = [physics.cart_position(name)]
        if name in self._pendulum_agents:
            exact.append(physics.pendulum_angle(name))
        exact = np.array(exact)
        sensors = self._scenario.sensors
        if sensors.ideal:
            return exact
        resolution = [sensors.cart_encoder_m_per_count, sensors.pendulum_encoder_rad_per_count][: exact.size]
        return quantize(exact, np.array(resolution))

    def _exact_velocities(self, physics: PlatformPhysics, name: str) -> np.ndarray:
        exact = [physics.cart_velocity(name)]
        if name in self._pendulum_agents:
            exact.append(physics.pendulum_angular_velocity(name))
        return np.array(exact)


def _wrap_angle(theta: float) -> float:
    """theta mapped to [-pi, pi): the angle to the nearest upright position (rad)."""
    return (theta + math.pi) % (2.0 * math.pi) - math.pi


def episode_steps(time_limit_s: float, control_timestep_s: float) -> int:
    """The number of control steps in an episode of ``time_limit_s``: time_limit / T, rounded to a
    whole number when it is one up to 1e-9 relative (0.2 / 0.001 = 200), else rounded up."""
    ratio = time_limit_s / control_timestep_s
    nearest = round(ratio)
    if nearest >= 1 and abs(ratio - nearest) <= 1e-9 * max(1.0, ratio):
        return int(nearest)
    return int(math.ceil(ratio))


def check_control_timestep(control_timestep_s: float, physics_timestep_s: float) -> int:
    """Physics steps per control step; ValueError unless control_timestep is a whole multiple (>= 1)."""
    ratio = control_timestep_s / physics_timestep_s
    nearest = round(ratio)
    if nearest < 1 or abs(ratio - nearest) > 1e-9 * max(1.0, ratio):
        raise ValueError(
            f"control.period_s ({control_timestep_s}) must be a whole multiple (>= 1) of physics.timestep_s "
            f"({physics_timestep_s}), got ratio {ratio:.9g}; choose period_s = n * timestep_s"
        )
    return int(nearest)


def load(
    scenario: Scenario,
    *,
    time_limit: float | None = None,
    random: int | np.random.RandomState | None = None,
    environment_kwargs: dict | None = None,
) -> control.Environment:
    """A dm_control Environment of the scenario's true plant running :class:`TrackingTask`.

    Args:
        scenario: the scenario (build it with ``mjbench.scenario.load_scenario``; ``.nominal()``
            for the plant of eq. 2.22-2.24 with ideal sensors).
        time_limit: episode length (s); default ``scenario.duration``. The episode has
            :func:`episode_steps` (time_limit, control.period_s) control steps.
        random: None (exact initial state) or a seed / RandomState for the task's initial
            pendulum-angle perturbation (see :class:`TrackingTask`).
        environment_kwargs: more keyword arguments of ``control.Environment`` (e.g.
            ``flat_observation=True``); not ``n_sub_steps``, which follows from the scenario.

    Raises:
        MjbenchInputError: for a scenario with a safety filter (this environment runs none; the
            PettingZoo environment does).
        ValueError: when ``control.period_s`` is not a whole multiple of ``physics.timestep_s``
            (before any Environment is built) or ``time_limit`` is not positive.
    """
    if scenario.safety.filter.kind != "none":
        from mjbench.errors import MjbenchInputError

        raise MjbenchInputError(
            f"scenario {scenario.name!r}: the dm_control environment runs no safety filter (safety.filter.kind: "
            f"{scenario.safety.filter.kind}); use mjbench.envs.parallel_env, which runs it, or set safety.filter.kind: none"
        )
    physics = PlatformPhysics.from_xml_string(build_plant(plant_parts(scenario)).to_xml())
    task = TrackingTask(scenario, random=random)
    return control.Environment(
        physics, task, **_environment_timing(scenario, physics, time_limit), **(environment_kwargs or {})
    )


def _environment_timing(scenario: Scenario, physics: PlatformPhysics, time_limit: float | None) -> dict:
    """``time_limit`` and ``control_timestep`` for ``control.Environment``, checked first.

    dm_control derives n_sub_steps = control_timestep / physics timestep (and refuses a
    non-multiple itself); the check here runs before, with a message that names the scenario
    keys, and also catches a scenario whose validation was bypassed (``model_construct``).
    dm_control ends the episode once step_count >= time_limit / control_timestep; a ratio
    like 1.001 / 0.001 = 1001.0000000000001 would add a step, so the limit is passed as
    (n - 1/2) control steps, which ends the episode after exactly n.
    """
    period = scenario.control.period_s
    check_control_timestep(period, physics.timestep())
    time_limit = scenario.duration if time_limit is None else time_limit
    if not (math.isfinite(time_limit) and time_limit > 0.0):
        raise ValueError(f"time_limit must be a positive number of seconds, got {time_limit}")
    steps = episode_steps(time_limit, period)
    return {"time_limit": (steps - 0.5) * period, "control_timestep": period}


__all__ = [
    "PlatformPhysics",
    "TrackingTask",
    "load",
    "episode_steps",
    "check_control_timestep",
    "UnknownCartError",
    "NoPendulumError",
    "INITIAL_KEYFRAME",
]
