"""A Gymnasium ``Env`` wrapping the dm_control environment (:func:`mjbench.envs.load`), for single-agent RL.

    from mjbench.envs.gymnasium_env import GymnasiumEnv
    env = GymnasiumEnv("paper", duration_s=20.0)
    observation, info = env.reset(seed=0)
    observation, reward, terminated, truncated, info = env.step(env.action_space.sample())

It is the dm_control environment unchanged (:mod:`mjbench.envs.dm_env_platform`: the true plant,
the hardware-like sensors, the leader, the reward -sum_i (y_i - y0)^2 - lambda sum_i theta_i^2
per control step) seen through Gymnasium's API; one agent commands every cart, and its
observation holds every cart's readings and y0 (a *centralized* controller: the distributed,
per-cart view with the law API's information limit is :func:`mjbench.envs.parallel.parallel_env`).

* ``observation_space``: with ``flatten=True`` (default) a float64 ``Box`` of the dm_control
  observation's entries concatenated in its key order (``observation_keys``: ``agent1/cart_position``,
  ..., ``leader_output``); with ``flatten=False`` a ``Dict`` of ``Box(1,)`` by key;
* ``action_space``: ``Box(-voltage_limit_v, voltage_limit_v, (N,))`` from the action spec, one voltage
  per cart in scenario order (values outside are clipped by the task, as dm_control's);
* ``terminated`` is always False (the dm_control task never ends early); ``truncated`` is True at the
  time limit (``duration_s``, default the scenario's ``duration``);
* ``reset(seed=s)`` seeds Gymnasium's ``np_random``; with ``random_start=True`` each episode's initial
  pendulum-angle perturbation (the task's ``random``) is drawn from it, else every episode starts
  exactly at the scenario's initial state (dm_control's ``random=None``, the thesis' start);
* ``info``: ``{"t": simulation time (s)}``.
"""

from __future__ import annotations


import numpy as np

try:
    import gymnasium as gym
    from gymnasium import spaces
except ImportError as error:  # pragma: no cover - the optional extra
    raise ImportError(
        "mjbench.envs.gymnasium_env needs the optional extra: python -m pip install 'mjbench[envs]' (gymnasium>=1.0)"
    ) from error

from mjbench.envs.dm_env_platform import load
from mjbench.envs.episode_scenario import resolve_scenario


class GymnasiumEnv(gym.Env):
    """The dm_control environment of a scenario as a ``gymnasium.Env`` (module docstring).

    Args:
        scenario: a Scenario, a scenario file or a built-in name.
        duration_s: episode length (s); default the scenario's ``duration``.
        random_start: perturb the initial pendulum angles from the seeded ``np_random``.
        flatten: a flat ``Box`` observation (default) or a ``Dict`` by dm_control key.
        overrides: ``key=value`` strings applied to a scenario file or name.
        environment_kwargs: more keyword arguments of :func:`mjbench.envs.load`'s environment.
    """

    metadata = {"render_modes": []}

    def __init__(self, scenario="paper", *, duration_s: float | None = None, random_start: bool = False,
                 flatten: bool = True, overrides=(), environment_kwargs: dict | None = None):
        self.scenario = resolve_scenario(scenario, overrides, duration_s)
        self.random_start = bool(random_start)
        self.flatten = bool(flatten)
        self._task_random = np.random.RandomState(0) if self.random_start else None
        self._env = load(self.scenario, random=self._task_random, environment_kwargs=environment_kwargs)
        spec = self._env.observation_spec()
        self.observation_keys = tuple(spec)
        self._sizes = [int(np.prod(spec[key].shape)) for key in self.observation_keys]
        if self.flatten:
            self.observation_space = spaces.Box(-np.inf, np.inf, shape=(sum(self._sizes),), dtype=np.float64)
        else:
            self.observation_space = spaces.Dict({key: spaces.Box(-np.inf, np.inf, shape=spec[key].shape, dtype=np.float64)
                                                  for key in self.observation_keys})
        action = self._env.action_spec()
        self.agent_names = tuple(action.name.split("\t"))
        self.action_space = spaces.Box(np.asarray(action.minimum, dtype=np.float64),
                                       np.asarray(action.maximum, dtype=np.float64), dtype=np.float64)
        self.render_mode = None

    @property
    def dm_env(self):
        """The wrapped dm_control ``control.Environment``."""
        return self._env

    def _observation(self, observation):
        if self.flatten:
            return np.concatenate([np.asarray(observation[key], dtype=np.float64).reshape(-1) for key in self.observation_keys])
        return {key: np.array(observation[key], dtype=np.float64).reshape(self.observation_space[key].shape)
                for key in self.observation_keys}

    def _info(self) -> dict:
        return {"t": float(self._env.physics.data.time)}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if self._task_random is not None:
            self._task_random.seed(int(self.np_random.integers(0, 2**31 - 1)))
        timestep = self._env.reset()
        return self._observation(timestep.observation), self._info()

    def step(self, action):
        timestep = self._env.step(np.asarray(action, dtype=np.float64).reshape(self.action_space.shape))
        reward = float(timestep.reward) if timestep.reward is not None else 0.0
        truncated = bool(timestep.last())
        return self._observation(timestep.observation), reward, False, truncated, self._info()

    def close(self) -> None:
        self._env.close()


__all__ = ["GymnasiumEnv"]
