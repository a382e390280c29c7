"""dm_control environments of the mjbench plant, for your own controllers and learning agents.

    from mjbench import envs
    env = envs.load(scenario, random=0)     # a dm_control.rl.control.Environment

See :mod:`mjbench.envs.dm_env_platform` for the physics accessors, observations, action and reward.

With the ``envs`` extra (``pip install "mjbench[envs]"``; docs/learning.md):

    env = envs.parallel_env("paper")        # a PettingZoo ParallelEnv, one agent per cart,
                                            # each seeing only what a law sees
    env = envs.GymnasiumEnv("paper")        # a gymnasium.Env wrapping the dm_control one
    envs.run_episode(env, envs.LawPolicy(env, "thesis"))   # a law of the law API as a policy

These load lazily, so the base package needs neither PettingZoo nor Gymnasium.
"""

from mjbench.envs.dm_env_platform import (
    INITIAL_KEYFRAME,
    NoPendulumError,
    PlatformPhysics,
    TrackingTask,
    UnknownCartError,
    check_control_timestep,
    episode_steps,
    load,
)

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


def __getattr__(name):
    """The learning environments (extra ``envs``), imported on first use."""
    if name in ("parallel_env", "CartsParallelEnv"):
        from mjbench.envs import parallel

        return getattr(parallel, name)
    if name == "GymnasiumEnv":
        from mjbench.envs.gymnasium_env import GymnasiumEnv

        return GymnasiumEnv
    if name in ("LawPolicy", "run_episode"):
        from mjbench.envs import policy

        return getattr(policy, name)
    raise AttributeError(f"module 'mjbench.envs' has no attribute {name!r}")
