"""A law of the law API (:mod:`mjbench.laws.api`) wrapped as a policy for :func:`mjbench.envs.parallel.parallel_env`.

    env = parallel_env("paper", message="action", duration_s=20.0)
    policy = LawPolicy(env, "thesis")                      # a name, a Law subclass or an instance
    observations, infos = env.reset(seed=0, options=policy.reset())
    while env.agents:
        observations, rewards, terminations, truncations, infos = env.step(policy(observations, infos))

Each agent's law is built exactly as the runner builds it (:func:`mjbench.laws.make_laws`: the
same :class:`~mjbench.laws.api.AgentContext`), and each step it is handed an
:class:`~mjbench.laws.api.Inputs` rebuilt from that agent's observation alone (readings,
in-neighbour messages, y0 where it hears the leader) and ``infos[agent]["t"]``: nothing else.
Its voltage and message are the action (the environment must be made with ``message="action"``:
a law chooses its own message); its ``reference_m`` goes to
:meth:`~mjbench.envs.parallel.CartsParallelEnv.report_references` (metrics and log only).
``reset()`` returns the reset options carrying each law's ``initial_message()``.

The same wrapper puts a learned policy and an analytic law on one footing: both act through
the same observation, so their episodes' metrics (``infos[agent]["metrics"]``) compare.
"""

from __future__ import annotations

import math

import numpy as np

from mjbench.laws.api import Inputs, check_command, law_label
from mjbench.laws.build import make_laws


class LawPolicy:
    """Per-agent laws driven through a :class:`~mjbench.envs.parallel.CartsParallelEnv`'s observations.

    Args:
        env: the environment (made with ``message="action"``, ``pad=False``).
        law: a registered name, a Law subclass or a configured instance; default the scenario's
            ``controller.law`` with its ``law_settings`` (as ``mjbench run``).
    """

    def __init__(self, env, law=None):
        if getattr(env, "message_mode", None) != "action":
            raise ValueError("LawPolicy needs parallel_env(..., message='action'): a law broadcasts its own message "
                             "(the thesis law its reference-model output), which the action must carry")
        if getattr(env, "pad", False):
            raise ValueError("LawPolicy reads the unpadded observation: make the environment with pad=False")
        self.env = env
        self.law = law
        self.laws: dict = {}
        self.reset()
        information = getattr(type(next(iter(self.laws.values()))), "information", "local")
        if information != "local":
            raise ValueError(f"law {self.label!r} has information = {information!r} (centralized): the environment's "
                             "observations are the distributed ones; it cannot be wrapped here")

    @property
    def label(self) -> str:
        return law_label(next(iter(self.laws.values()))) if self.laws else str(self.law)

    def reset(self) -> dict:
        """Fresh laws for a new episode; returns ``{"initial_messages": {agent: m}}`` for ``env.reset(options=...)``."""
        self.laws = make_laws(self.env.scenario, self.law)
        self._split = {}
        for name, law in self.laws.items():
            context = law.context
            n, d = context.n_states, len(context.in_neighbours)
            self._split[name] = (n, d, context.hears_leader)
        return {"initial_messages": {name: float(law.initial_message()) for name, law in self.laws.items()}}

    def inputs(self, agent: str, observation, info: dict) -> Inputs:
        """The law API's inputs of ``agent`` from its observation and the time in its info."""
        n, d, hears_leader = self._split[agent]
        vector = np.asarray(observation, dtype=np.float64)
        measurement = vector[:n].copy()
        measurement.setflags(write=False)
        messages = tuple(float(m) for m in vector[n:n + d])
        leader = float(vector[n + d]) if hears_leader else None
        return Inputs(float(info["t"]), measurement, messages, leader, None)

    def __call__(self, observations: dict, infos: dict) -> dict:
        """The actions ``{agent: [voltage_v, message_m]}`` of the live agents (and their references reported)."""
        actions, references = {}, {}
        for agent, observation in observations.items():
            if agent not in self.laws:
                continue
            law = self.laws[agent]
            inputs = self.inputs(agent, observation, infos[agent])
            command = check_command(law.step(inputs), law_label(law), agent, inputs.time_s)
            actions[agent] = np.array([command.voltage_v, command.message], dtype=np.float64)
            references[agent] = None if command.reference_m is None or math.isnan(command.reference_m) else command.reference_m
        self.env.report_references(references)
        return actions


def run_episode(env, policy, *, seed: int | None = None, options: dict | None = None) -> dict:
    """One episode of ``policy(observations, infos) -> actions``; a :class:`LawPolicy` is reset first.

    Returns ``{"returns": {agent: float}, "steps": int, "metrics": the final metrics object,
    "ended": {...}}``."""
    if isinstance(policy, LawPolicy):
        options = {**(options or {}), **policy.reset()}
    observations, infos = env.reset(seed=seed, options=options)
    returns = {agent: 0.0 for agent in env.agents}
    steps = 0
    while env.agents:
        observations, rewards, terminations, truncations, infos = env.step(policy(observations, infos))
        for agent, r in rewards.items():
            returns[agent] += r
        steps += 1
    final = next(iter(infos.values()))
    return {"returns": returns, "steps": steps, "metrics": final.get("metrics"), "ended": final.get("ended")}


__all__ = ["LawPolicy", "run_episode"]
