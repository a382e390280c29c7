"""dm_control environments of the mjbench plant, for your own controllers and learning agents.

    from mjbench import envs
    env = envs.load(scenario, random=0)     # a dm_control.rl.control.Environment

See :mod:`mjbench.envs.dm_env_platform` for the physics accessors, observations, action and reward.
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
