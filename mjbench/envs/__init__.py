"""dm_control environments of the mjbench plant, for your own controllers and learning agents.

    from mjbench import envs
    env = envs.load(scenario, random=0)     # a dm_control.rl.control.Environment

See :mod:`mjbench.envs.dm_env_platform` for the physics accessors, observations, action and reward.

With the ``envs`` extra (``pip install "mjbench[envs]"``; docs/learning.md):

    env = envs.parallel_env("paper")        # a PettingZoo ParallelEnv, one agent per cart,
                                            # each seeing only what a law sees
    env = envs.GymnasiumEnv("paper")        # a gymnasium.Env wrapping the dm_control one
    envs.run_episode(env, envs.LawPolicy(env, "thesis"))   # a law of the law API as a policy

Every name loads on first use, so the base package needs neither PettingZoo nor Gymnasium (and
``import mjbench.envs`` no dm_control); without the extra, asking for one of these says what to install.
"""

from mjbench._exports import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(__name__, {
    "PlatformPhysics": "mjbench.envs.dm_env_platform:PlatformPhysics",
    "TrackingTask": "mjbench.envs.dm_env_platform:TrackingTask",
    "load": "mjbench.envs.dm_env_platform:load",
    "episode_steps": "mjbench.envs.dm_env_platform:episode_steps",
    "check_control_timestep": "mjbench.envs.dm_env_platform:check_control_timestep",
    "UnknownCartError": "mjbench.envs.dm_env_platform:UnknownCartError",
    "NoPendulumError": "mjbench.envs.dm_env_platform:NoPendulumError",
    "INITIAL_KEYFRAME": "mjbench.envs.dm_env_platform:INITIAL_KEYFRAME",
    "parallel_env": "mjbench.envs.parallel:parallel_env",
    "CartsParallelEnv": "mjbench.envs.parallel:CartsParallelEnv",
    "GymnasiumEnv": "mjbench.envs.gymnasium_env:GymnasiumEnv",
    "LawPolicy": "mjbench.envs.policy:LawPolicy",
    "run_episode": "mjbench.envs.policy:run_episode",
}, extras={"envs": ("parallel_env", "CartsParallelEnv", "GymnasiumEnv")})
