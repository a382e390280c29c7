"""A PettingZoo ``ParallelEnv`` of the true plant: one agent per cart, each seeing what a law sees.

    from mjbench.envs.parallel import parallel_env
    env = parallel_env("paper", duration_s=20.0)            # a built-in name, a path or a Scenario
    observations, infos = env.reset(seed=0)
    while env.agents:
        actions = {agent: env.action_space(agent).sample() for agent in env.agents}
        observations, rewards, terminations, truncations, infos = env.step(actions)

The environment is the runner's machinery stepped by hand, not a second simulator: the plant
(:func:`mjbench.platform.builder.build_plant`), the sensors and the fault injector of the
reference dispatcher (:class:`mjbench.sim.dispatcher.NetworkDispatcher`, whose control tick is
split here in two: *observe* at t = kT, *act* with the policy's voltages), the leader, and the
runner's stepping core (:class:`mjbench.stepping.core.RunCore`: the Python record store, the
run's watch with its monitor, events and stop rule, the MCAP log
:class:`mjbench.io.mcap_log.McapSink`), advanced one control period per step. Driving it with a law wrapped as a policy
(:class:`mjbench.envs.policy.LawPolicy`) gives the trajectory of ``mjbench run`` with
``controller.implementation: reference`` bit for bit (tests/test_envs_learning.py).

One step of the environment is one control period T = ``control.period_s``:

1. the observation of tick k (t = kT), already returned, holds agent i's readings and messages;
2. ``step(actions)``: the voltages (V) go through the actuator faults and the +/- ``voltage_limit_v``
   DAC clip to the motors and are held (ZOH) over ``control_substeps`` MuJoCo steps; each agent's
   message of tick k is sent (delivered at tick k + 1); the leader advances to (k + 1) T;
3. the run monitor checks the plant every ``safety.check_period_s`` (as in the runner);
4. the observation of tick k + 1 is read (sensors, sensor faults, link faults), and the rewards.

**Observation of agent i** (a float64 ``Box`` of its own length; ``observation_layout(agent)``
names the entries), exactly the ``Inputs`` of the law API (:mod:`mjbench.laws.api`), in order:

* its own readings in the design model's state order, after the sensor faults: [x, theta, xdot,
  thetadot] for a pendulum cart, [x, xdot] for a bare cart (quantized encoders in m and rad,
  filtered velocities; exact values with ``sensors.ideal``);
* the latest message of each in-neighbour (``graph`` in-neighbours, in the context's order),
  after the link faults (delay, loss, cut hold the last delivered value; ``false_reference``);
* y0, the leader's output (m), only if agent i hears the leader (k_i = 1); absent otherwise.

The time t = kT is in ``infos[agent]["t"]`` (a law is given it too). With ``pad=True`` every
agent gets the same shape, ``[readings padded to the most states | messages padded to the most
in-neighbours | y0 slot]`` followed by a 0/1 mask of the same length saying which entries exist.

**Messages** (``message=``): ``"output"`` (default): each agent broadcasts its own measured cart
position (its reading x after sensor faults; what the ``consensus`` law sends), and the action is
the voltage alone, shape (1,). ``"action"``: the action is ``[voltage_v, message_m]``, shape (2,),
and the agent broadcasts what it chooses (the thesis law sends its reference-model output y_ri).
Before the first step every agent has sent 0.0 (``reset(options={"initial_messages": {...}})``
sets it, as a law's ``initial_message()`` does).

**Action**: volts, ``Box(-voltage_limit_v, voltage_limit_v)``; like a law's voltage it is the
command *before* the actuator faults and the DAC clip, so a value outside the box is clipped by
the DAC, not refused. A non-finite voltage ends the episode (``nonfinite``, as in the runner).

**Reward** of agent i for the step from t_k to t_{k+1} (T = control period):

    r_i = -T * [ (y_i(t_{k+1}) - y0(t_{k+1}))^2 + energy_weight * u_i(t_k)^2 ]     if t_{k+1} in W
    r_i = 0                                                                         otherwise

with y_i the cart's *true* displacement (MuJoCo, as the metrics use), y0 the leader's output,
u_i the applied voltage (after actuator faults and the clip), W = [t0, t1] the scenario's
analysis window (``analysis.window_start_s``..end; as in the runner, (0, t1) when the episode
ends before t0; ``reward_window="all"`` rewards every step). Summed over an episode, the return
of agent i is -(t1 - t0) * rms_tracking_error_m^2 - energy_weight * control_energy_v2_s of the
metrics object, up to the metrics' sampling (every ``outputs.record_period_s``, the rewards
every tick) and one tick at the ends. At a monitor failure every agent also gets
``-failure_penalty`` (default 1.0 m^2 s; without it a negative reward would pay for ending early).

**Termination**: the runner's stop rule (:func:`mjbench.stepping.watch.stop_reason_of`, applied
by the episode's watch every ``safety.check_period_s``) with the environment's ``on_failure``:
``"stop"`` (the default, as learning environments do) ends the episode for every agent
(terminated) at the first run-monitor event of a kind in ``safety.failures`` (default pendulum
past 20 deg, non-finite state, MuJoCo warning); ``"continue"`` goes on past it (the failure
penalty is charged at each failure event); None follows the scenario's ``safety.on_failure``
(whose default is ``continue``). A non-finite state or voltage always ends it. The scenario's
``duration`` (or ``duration_s``) truncates it.
The last infos carry ``metrics``, the metrics object of ``mjbench run`` (the runner's own
:func:`mjbench.runner.summarize_run` of the recorded series) and ``ended``.

**Global state**: off by default. ``global_state=True`` adds ``state()`` / ``state_space`` (for a
centralized critic) = [t, y0, qpos, qvel, act] of MuJoCo and ``infos[agent]["global_state"]``; every
info says ``"global_state_used": True/False``, and so do the MCAP log's law settings and the
final ``metrics["learning_env"]``, so an evaluation can tell.

**Seeding**: ``reset(seed=s)`` runs the episode with scenario seed s (the random faults'
streams, exactly as ``mjbench run --set seed=s``); with ``initial_angle_jitter_rad`` > 0 each
pendulum also starts at a uniform draw in +/- jitter from ``numpy.random.default_rng(s)``, the
rule of ``mjbench suite`` (one home: ``mjbench.scenario.seeding.with_seed``). ``reset()`` without a seed continues
with s + 1, s + 2, ... (the first episode without any seed uses the scenario's ``seed``).

**Log**: ``log=DIR`` writes DIR/episode_NNNN.mcap per episode (the run log of ``mjbench run``,
readable by ``mjbench replay`` and :func:`mjbench.io.replay.read_log`), finished when the episode
ends, at the next ``reset`` or at ``close``.
"""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np

try:
    from pettingzoo import ParallelEnv
    from gymnasium import spaces
except ImportError as error:  # pragma: no cover - the optional extra
    raise ImportError(
        "mjbench.envs.parallel needs the optional extra: python -m pip install 'mjbench[envs]' "
        "(pettingzoo>=1.24, gymnasium>=1.0)"
    ) from error

from mjbench.adverse.monitors import Event
from mjbench.scenario.parts import communication_graph, plant_parts
from mjbench.envs.episode_scenario import resolve_scenario
from mjbench.laws.api import AdaptationSchedule, AgentContext, Inputs, Law
from mjbench.laws.build import agent_contexts
from mjbench.platform.builder import build_plant
from mjbench.scenario.schema import Scenario
from mjbench.sim.dispatcher import NetworkDispatcher
from mjbench.stepping.core import RunCore, RunParts, check_design
from mjbench.stepping.status import RunStatus
from mjbench.scenario.seeding import with_seed  # noqa: F401 (also imported from here)

MESSAGE_MODES = ("output", "action")
REWARD_WINDOWS = ("analysis", "all")
ON_FAILURE = ("stop", "continue", None)  # None: the scenario's safety.on_failure
DEFAULT_FAILURE_PENALTY = 1.0
ENV_NAME = "mjbench_carts_v0"


class ExternalPolicyLaw(Law):
    """The placeholder law of an agent driven from outside (a policy through :func:`parallel_env`).

    It is never stepped: the environment hands its observation to the policy and takes the
    action back. It carries the agent's :class:`AgentContext` (the log's measured-state width)
    and names the run in the log (``law: external_policy``)."""

    name = "external_policy"
    summary = "an agent driven by an external policy through mjbench.envs.parallel_env"

    def __init__(self):
        self._settings = {}

    def step(self, inputs: Inputs):  # pragma: no cover - the environment never calls it
        raise RuntimeError("an external policy's law is driven by parallel_env.step, not stepped")


class SplitDispatcher(NetworkDispatcher):
    """The reference dispatcher with its tick split in two: :meth:`observe` (steps 1-2 of
    :meth:`NetworkDispatcher.tick`: readings, sensor faults, sent messages, link faults) and
    :meth:`act` (steps 3-4 without the law: the safety filter, actuator faults, the clip, ``data.ctrl``, the
    messages, the leader): the observation is the tick's own ``read_and_send`` and ``deliver``,
    in the same order, so the random faults draw the same numbers. Never installed as ``mjcb_control``: the environment calls it."""

    def observe(self, data, tick: int) -> list[Inputs]:
        t = tick * self.period_s
        measurements, sent, y0 = self.read_and_send(data, t)
        inputs = []
        for k, _law, _label, name, pick_neighbours, hears_leader, _global in self._plan:
            if self.faults is None:
                neighbour_messages = pick_neighbours(sent)
                leader_message = y0 if hears_leader else None
            else:
                neighbour_messages, leader_message = self.deliver(k, name, hears_leader, t, sent, y0)
            inputs.append(Inputs(t, measurements[k], tuple(neighbour_messages), leader_message, None))
        self._observed = (tick, t, measurements, y0)
        return inputs

    def act(self, data, commanded: list[float], outgoing: list[float], references: list[float]) -> list[float]:
        """Apply the commanded voltages of the observed tick; returns the applied ones (V)."""
        tick, t, measurements, y0 = self._observed
        applied = self.actuate(t, data, measurements, commanded)
        self.last_tick = tick
        self._latest = None
        self._latest_values = (t, measurements, list(references), y0, applied, False, list(commanded), tuple(self.messages))
        self.messages = list(outgoing)
        self.leader.advance(t)
        if self.on_tick is not None:  # the record store, as after a tick of the installed callback
            self.on_tick(self)
        return applied


class CartsParallelEnv(ParallelEnv):
    """The environment of :func:`parallel_env` (the module docstring is its documentation)."""

    metadata = {"render_modes": [], "name": ENV_NAME, "is_parallelizable": True}

    def __init__(self, scenario: Scenario, *, global_state: bool = False, log=None, message: str = "output",
                 energy_weight: float = 0.0, failure_penalty: float = DEFAULT_FAILURE_PENALTY,
                 reward_window: str = "analysis", initial_angle_jitter_rad: float = 0.0, pad: bool = False,
                 on_failure: str | None = "stop"):
        if on_failure not in ON_FAILURE:
            raise ValueError(f"on_failure must be one of {ON_FAILURE}, got {on_failure!r}")
        self.on_failure = on_failure
        if message not in MESSAGE_MODES:
            raise ValueError(f"message must be one of {MESSAGE_MODES}, got {message!r}")
        if reward_window not in REWARD_WINDOWS:
            raise ValueError(f"reward_window must be one of {REWARD_WINDOWS}, got {reward_window!r}")
        for label, value in (("energy_weight", energy_weight), ("failure_penalty", failure_penalty),
                             ("initial_angle_jitter_rad", initial_angle_jitter_rad)):
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{label} must be finite and >= 0, got {value}")
        self.scenario = scenario
        self.design = check_design(scenario)
        self.global_state = bool(global_state)
        self.message_mode = message
        self.energy_weight = float(energy_weight)
        self.failure_penalty = float(failure_penalty)
        self.reward_window = reward_window
        self.initial_angle_jitter_rad = float(initial_angle_jitter_rad)
        self.pad = bool(pad)
        self.log_dir = None if log is None else Path(log)
        self.render_mode = None
        self.contexts: dict[str, AgentContext] = agent_contexts(scenario)
        self.possible_agents = list(self.contexts)
        self.agents: list[str] = []
        self.period_s = scenario.control.period_s
        self.substeps = scenario.control_substeps
        self.n_ticks = int(round(scenario.duration / scenario.physics.timestep_s)) // self.substeps
        self.voltage_limit_v = float(scenario.platform.motor.voltage_limit_v)
        self._layouts = {name: self._layout(c) for name, c in self.contexts.items()}
        self._widths = (max(c.n_states for c in self.contexts.values()),
                        max(len(c.in_neighbours) for c in self.contexts.values()))
        self.observation_spaces = {name: self._make_observation_space(name) for name in self.possible_agents}
        low = [-self.voltage_limit_v] + ([-scenario.platform.track_length_m] if message == "action" else [])
        self.action_spaces = {name: spaces.Box(np.array(low), -np.array(low), dtype=np.float64)
                               for name in self.possible_agents}
        self._next_seed = int(scenario.seed)
        self._episode = -1
        self._core = None  # the episode's RunCore (mjbench.stepping.core)
        self._open = False  # its sinks not yet finished
        self._references: dict[str, float] = {}
        self._plant = None
        self._data = None
        if self.global_state:
            self.state_space = spaces.Box(-np.inf, np.inf, shape=(self._state_size(),), dtype=np.float64)

    # ------------------------------------------------------------------ spaces

    @staticmethod
    def _layout(context: AgentContext) -> tuple[str, ...]:
        leader = ("y0",) if context.hears_leader else ()
        return tuple(context.state_names) + tuple(f"message:{j}" for j in context.in_neighbours) + leader

    def observation_layout(self, agent: str) -> tuple[str, ...]:
        """The names of the entries of ``agent``'s observation (unpadded; see the module docstring)."""
        return self._layouts[agent]

    def _make_observation_space(self, agent: str) -> spaces.Box:
        if self.pad:
            size = 2 * (sum(self._widths) + 1)
        else:
            size = len(self._layouts[agent])
        return spaces.Box(-np.inf, np.inf, shape=(size,), dtype=np.float64)

    def observation_space(self, agent: str) -> spaces.Box:
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Box:
        return self.action_spaces[agent]

    def _state_size(self) -> int:
        model = build_plant(plant_parts(self.scenario)).model
        return 2 + model.nq + model.nv + model.na

    def state(self) -> np.ndarray:
        """[t, y0, qpos, qvel, act]: the plant's full state, only with ``global_state=True``."""
        if not self.global_state:
            raise RuntimeError("state() is the global state, off by default: make the environment with "
                               "parallel_env(..., global_state=True) (it is then recorded in every info)")
        if self._data is None:
            raise RuntimeError("call reset() first")
        d = self._data
        return np.concatenate(([float(d.time), self._dispatcher.leader.output_m], d.qpos, d.qvel, d.act))

    # ------------------------------------------------------------------ episode

    def reset(self, seed: int | None = None, options: dict | None = None):
        if mujoco.get_mjcb_control() is not None:  # mj_step would call it: another simulation's controller
            raise RuntimeError("an mjcb_control callback is installed (a run in progress in this process?); "
                               "parallel_env steps the plant itself and cannot run inside another simulation")
        self._finish_log(RunStatus("stopped", self._time(), "reset before the episode ended"))
        if seed is not None:
            if isinstance(seed, bool) or int(seed) != seed or int(seed) < 0:
                raise ValueError(f"reset(seed={seed!r}): give a whole number >= 0 (the command line's seed rule)")
            self._next_seed = int(seed)
        episode_seed = self._next_seed
        self._next_seed += 1
        self._episode += 1
        scenario = with_seed(self.scenario, episode_seed, self.initial_angle_jitter_rad)
        self.episode_scenario = scenario
        options = dict(options or {})
        plant = build_plant(plant_parts(scenario))
        graph = communication_graph(scenario)
        laws = {}
        for name, context in self.contexts.items():
            law = ExternalPolicyLaw()
            law.setup(context)
            laws[name] = law
        schedule = AdaptationSchedule(scenario.adaptation.mode, scenario.adaptation.switch_time_s)
        dispatcher = SplitDispatcher(scenario, plant, graph, laws, schedule)
        initial = options.get("initial_messages") or {}
        unknown = set(initial) - set(self.possible_agents)
        if unknown:
            raise ValueError(f"initial_messages for unknown agents {sorted(unknown)}; the agents are {self.possible_agents}")
        dispatcher.messages = [float(initial.get(name, 0.0)) for name in dispatcher.names]
        data = plant.make_data()
        dispatcher.start(data)
        self._plant, self._data, self._dispatcher = plant, data, dispatcher
        self._names = dispatcher.names
        self._slide = [plant.cart(name).slide_qpos for name in self._names]
        self._tick = 0
        self._references = {}
        self._returns = {name: 0.0 for name in self._names}
        t0, t1 = scenario.analysis_window_s
        self._window = (t0, t1) if t1 > t0 else (0.0, t1)
        sinks, log_path = (), None
        if self.log_dir is not None:
            from mjbench.io.mcap_log import McapSink

            log_path = self.log_dir / f"episode_{self._episode:04d}.mcap"
            sinks = (McapSink(log_path),)
        parts = RunParts(self.design, plant, dispatcher, ExternalPolicyLaw.name, self._env_settings())
        self._core = RunCore(scenario, parts, data, sinks=sinks, safety=self._safety(scenario))
        self._core.start()
        self._open = True
        self.log_path = log_path
        self.agents = list(self.possible_agents)
        observations = self._observe()
        infos = {name: self._info(name) for name in self.agents}
        for name in self.agents:
            infos[name]["seed"] = episode_seed
            if log_path is not None:
                infos[name]["log_path"] = str(log_path)
        return observations, infos

    def report_references(self, references: dict) -> None:
        """The reference y_ri (m) each agent tracks this step, for the metrics' RMS(y - y_r), the log
        and the figures only (never observed by anyone): what a law returns as ``reference_m``.
        Call before :meth:`step`; it holds for that step."""
        self._references = {name: float(value) for name, value in references.items() if value is not None}

    def step(self, actions: dict):
        if not self.agents:
            raise RuntimeError("the episode is over: call reset()")
        missing = [name for name in self.agents if name not in actions]
        if missing:
            raise KeyError(f"no action for agents {missing}; every live agent acts every step ({self.agents})")
        unknown = [name for name in actions if name not in self.agents]
        if unknown:
            raise KeyError(f"actions for {unknown}, which are not live agents of this episode ({self.agents})")
        width = 2 if self.message_mode == "action" else 1
        commanded, outgoing = [], []
        for name, inputs in zip(self._names, self._inputs):
            action = np.asarray(actions[name], dtype=np.float64).reshape(-1)
            if action.shape != (width,):
                raise ValueError(f"agent {name!r}: action must have shape ({width},) "
                                 f"({'[voltage_v, message_m]' if width == 2 else '[voltage_v]'}), got {action.shape}")
            commanded.append(float(action[0]))
            outgoing.append(float(action[1]) if width == 2 else float(inputs.measurement[0]))
        references = [self._references.get(name, math.nan) for name in self._names]
        self._references = {}
        dispatcher, data, core = self._dispatcher, self._data, self._core
        t = self._tick * self.period_s
        bad = [k for k, u in enumerate(commanded) if not math.isfinite(u)]
        if bad:
            k = bad[0]
            new_events = core.watch.add([Event(round(t, 9), "nonfinite", self._names[k],
                                               f"policy returned voltage {commanded[k]} for agent {self._names[k]!r} at t = {t:.3f} s")])
            applied = [0.0] * len(commanded)
        else:
            applied = dispatcher.act(data, commanded, outgoing, references)  # recorded by the core's store
            new_events = core.advance(self.substeps)
            self._tick += 1
        failures = set(core.watch.safety.failures) | {"nonfinite"}
        failed = [e for e in new_events if e.kind in failures]
        terminated = bool(core.watch.stop_reason)
        truncated = not terminated and self._tick >= self.n_ticks
        observations = self._observe()
        t_next = self._tick * self.period_s
        rewards = {}
        counted = self.reward_window == "all" or (self._window[0] - 1e-9 <= t_next <= self._window[1] + 1e-9)
        y0 = dispatcher.leader.output_m
        qpos = data.qpos
        for name, slide, u in zip(self._names, self._slide, applied):
            r = 0.0
            if counted:
                error = float(qpos[slide]) - y0
                r = -self.period_s * (error * error + self.energy_weight * u * u)
            if failed:
                r -= self.failure_penalty
            rewards[name] = r
            self._returns[name] += r
        infos = {name: self._info(name) for name in self._names}
        for name in self._names:
            infos[name]["events"] = [e.to_dict() for e in new_events]
        if terminated or truncated:
            status = core.watch.status(float(data.time))
            metrics = self._episode_metrics(status)
            for name in self._names:
                infos[name]["metrics"] = metrics
                infos[name]["ended"] = dict(metrics["ended"])
                infos[name]["episode_return"] = self._returns[name]
            self.agents = []
        terminations = {name: bool(terminated) for name in self._names}
        truncations = {name: bool(truncated) for name in self._names}
        return observations, rewards, terminations, truncations, infos

    def close(self) -> None:
        self._finish_log(RunStatus("stopped", self._time(), "environment closed"))

    # ------------------------------------------------------------------ internals

    def _time(self) -> float:
        return 0.0 if self._data is None else round(float(self._data.time), 9)

    def _env_settings(self) -> dict:
        return {"environment": ENV_NAME, "global_state_used": self.global_state, "message": self.message_mode,
                "energy_weight": self.energy_weight, "failure_penalty": self.failure_penalty,
                "reward_window": self.reward_window, "initial_angle_jitter_rad": self.initial_angle_jitter_rad}

    def _observe(self) -> dict:
        self._inputs = self._dispatcher.observe(self._data, self._tick)
        return {name: self._vector(name, inputs) for name, inputs in zip(self._names, self._inputs)}

    def _vector(self, name: str, inputs: Inputs) -> np.ndarray:
        leader = () if inputs.leader_message is None else (inputs.leader_message,)
        if not self.pad:
            return np.array((*inputs.measurement, *inputs.neighbour_messages, *leader), dtype=np.float64)
        n_max, d_max = self._widths
        values = np.zeros(2 * (n_max + d_max + 1))
        mask = values[n_max + d_max + 1:]
        n, d = len(inputs.measurement), len(inputs.neighbour_messages)
        values[:n] = inputs.measurement
        mask[:n] = 1.0
        values[n_max:n_max + d] = inputs.neighbour_messages
        mask[n_max:n_max + d] = 1.0
        if leader:
            values[n_max + d_max] = leader[0]
            mask[n_max + d_max] = 1.0
        return values

    def _info(self, name: str) -> dict:
        info = {"t": self._tick * self.period_s, "global_state_used": self.global_state}
        if self.global_state:
            info["global_state"] = self.state()
        return info

    def _safety(self, scenario: Scenario):
        """The safety settings the episode's watch applies: the scenario's, with the
        environment's ``on_failure`` unless that is None."""
        if self.on_failure is None:
            return scenario.safety
        return scenario.safety.model_copy(update={"on_failure": self.on_failure})

    def _episode_metrics(self, status: RunStatus) -> dict:
        """The episode's metrics object (the runner's summary); finishes its log."""
        core = self._core
        if not core.store.count:
            events = core.watch.events + [Event(e.time_s, e.kind, e.target, e.fault)
                                          for e in (core.dispatcher.faults.events if core.dispatcher.faults else ())]
            self._finish_log(status)
            return {"window_s": list(self._window), "agents": {}, "events": [e.to_dict() for e in events],
                    "ended": {"state": status.state, "time_s": status.time_s, "reason": status.reason},
                    "learning_env": self._env_settings()}
        _, metrics, _, scheduled = core.summary(status)
        self._finish_log(status, scheduled)
        metrics["learning_env"] = self._env_settings()
        return metrics

    def _finish_log(self, status: RunStatus, scheduled=()) -> None:
        """Close the episode's sinks once (at its end, the next ``reset`` or ``close``)."""
        if self._core is not None and self._open:
            self._open = False
            self._core.close(status, scheduled)

    def series(self):
        """The recorded signals of the current (or last) episode (:class:`mjbench.sim.metrics.TimeSeries`),
        sampled every ``outputs.record_period_s`` as ``mjbench run`` records them."""
        return self._core.series()


def parallel_env(scenario="paper", *, global_state: bool = False, log=None, message: str = "output",
                 energy_weight: float = 0.0, failure_penalty: float = DEFAULT_FAILURE_PENALTY,
                 reward_window: str = "analysis", initial_angle_jitter_rad: float = 0.0, pad: bool = False,
                 duration_s: float | None = None, overrides=(), on_failure: str | None = "stop") -> CartsParallelEnv:
    """A PettingZoo ParallelEnv of the scenario's true plant, one agent per cart (module docstring).

    Args:
        scenario: a :class:`Scenario`, a scenario file or a built-in name ("paper", "adverse/link_cut").
        global_state: expose the full plant state (``state()``, ``infos[...]["global_state"]``); off
            by default, and recorded in every info, the log and the final metrics.
        log: a folder: each episode writes FOLDER/episode_NNNN.mcap (the run log of ``mjbench run``).
        message: ``"output"`` (broadcast the measured position; action = [voltage]) or ``"action"``
            (action = [voltage, message]).
        energy_weight: weight (m^2 / V^2) of u^2 in the reward; 0 by default.
        failure_penalty: subtracted from every agent's reward at a monitor failure.
        reward_window: ``"analysis"`` (the scenario's analysis window, as its metrics) or ``"all"``.
        initial_angle_jitter_rad: seeded start-angle jitter of the pendulums (the suite's rule).
        pad: one observation shape for every agent (padding and a presence mask).
        duration_s: episode length (s), default the scenario's ``duration``.
        overrides: ``key=value`` strings applied to a scenario file or name (as ``--set``).
        on_failure: ``"stop"`` (end the episode at a failure), ``"continue"``, or None (the
            scenario's ``safety.on_failure``); see the module docstring's Termination.
    """
    resolved = resolve_scenario(scenario, overrides, duration_s)
    return CartsParallelEnv(resolved, global_state=global_state, log=log, message=message, energy_weight=energy_weight,
                            failure_penalty=failure_penalty, reward_window=reward_window,
                            initial_angle_jitter_rad=initial_angle_jitter_rad, pad=pad, on_failure=on_failure)


__all__ = ["parallel_env", "CartsParallelEnv", "ExternalPolicyLaw", "SplitDispatcher", "with_seed"]
