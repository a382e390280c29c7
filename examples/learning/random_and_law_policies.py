"""Policies through the PettingZoo environment of the carts: random, scripted, and the thesis law.

    python -m pip install -e ".[envs]"          # pettingzoo, gymnasium
    python examples/learning/random_and_law_policies.py [--duration 6] [--episodes 3] [--log DIR]

Nothing is trained. Each policy acts on the per-agent observations of
``mjbench.envs.parallel.parallel_env`` (its own readings, its in-neighbours' messages, y0 only
where it hears the leader; docs/learning.md) and the script prints, per agent, the episode
return and the RMS tracking error RMS(y - y0) of the episode's metrics object, which is the
object ``mjbench run`` writes to metrics.json (so a learned policy's numbers sit beside the
analytic laws'). Runs from any folder on the built-in scenario "paper" (its leader's square
wave moved to start at 1 s so that a short episode has something to follow).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from mjbench.envs.parallel import parallel_env
from mjbench.envs.policy import LawPolicy, run_episode

OVERRIDES = ["leader.command.start_s=1.0", "adaptation.switch_time_s=1.0"]


class RandomPolicy:
    """Uniform voltages in a quarter of the DAC range (the full range tips a pendulum in a few ms)."""

    def __init__(self, env, seed: int, scale: float = 0.25):
        self.env, self.rng, self.scale = env, np.random.default_rng(seed), scale

    def __call__(self, observations, infos):
        return {agent: self.scale * self.rng.uniform(self.env.action_space(agent).low, self.env.action_space(agent).high)
                for agent in observations}


class ScriptedPolicy:
    """A hand-written decentralized state feedback on the own readings towards what the agent hears
    (the leader's y0, else its in-neighbour's broadcast position): the Table 2.4 gains of the paper's
    carts rounded by hand, no integrator, no reference model. An example of reading the observation."""

    GAINS = {  # u = -(k_x (x - target) + k_theta theta + k_xdot xdot + k_thetadot thetadot), V per SI unit
        "agent1": {"x": -60.0, "theta": 135.0, "xdot": -45.0, "thetadot": 25.0},   # long pendulum
        "agent2": {"x": 320.0, "xdot": 18.0},                                       # bare cart
        "agent3": {"x": -35.0, "theta": 60.0, "xdot": -28.0, "thetadot": 9.0},     # medium pendulum
    }

    def __init__(self, env):
        self.layout = {agent: env.observation_layout(agent) for agent in env.possible_agents}

    def __call__(self, observations, infos):
        actions = {}
        for agent, obs in observations.items():
            entry = dict(zip(self.layout[agent], obs))
            heard = [v for k, v in entry.items() if k.startswith("message:")]
            target = entry["y0"] if "y0" in entry else float(np.mean(heard)) if heard else 0.0
            gains = self.GAINS[agent]
            u = -sum(k * (entry[name] - (target if name == "x" else 0.0)) for name, k in gains.items())
            actions[agent] = np.array([u])
        return actions


def report(label: str, result: dict, seconds: float) -> None:
    metrics = result["metrics"]
    print(f"{label}: {result['steps']} steps in {seconds:.2f} s ({result['steps'] / seconds:.0f} steps/s), "
          f"{result['ended']['state']}" + (f" ({result['ended']['reason']})" if result["ended"]["reason"] else ""))
    for agent, m in metrics["agents"].items():
        print(f"    {agent}: return {result['returns'][agent]:+.3e}   RMS(y - y0) {m['rms_tracking_error_m'] * 100:7.3f} cm")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=6.0, help="episode length (s)")
    parser.add_argument("--episodes", type=int, default=3, help="episodes of the random policy")
    parser.add_argument("--log", default=None, help="write each episode's MCAP log to this folder")
    args = parser.parse_args()

    env = parallel_env("paper", duration_s=args.duration, overrides=OVERRIDES, log=args.log)
    for episode in range(args.episodes):
        start = time.perf_counter()
        result = run_episode(env, RandomPolicy(env, seed=episode), seed=episode)
        report(f"random, episode {episode} (seed {episode})", result, time.perf_counter() - start)
    start = time.perf_counter()  # deterministic: the paper scenario has no random faults
    result = run_episode(env, ScriptedPolicy(env), seed=0)
    report("scripted feedback", result, time.perf_counter() - start)

    # the analytic law as a policy: the thesis law's message is its reference-model output, so the
    # action carries it (message="action"); the same env with adaptation off is the suite's baseline
    results = {}
    for label, extra in (("thesis law, adaptation off (the leaderboard's base)", ["adaptation.mode=off"]),
                         ("thesis law, adaptation on", [])):
        law_env = parallel_env("paper", duration_s=args.duration, overrides=OVERRIDES + extra, message="action")
        start = time.perf_counter()
        results[label] = run_episode(law_env, LawPolicy(law_env, "thesis"), seed=0)
        report(label, results[label], time.perf_counter() - start)
    base, on = (r["metrics"]["agents"] for r in results.values())
    ratio = np.mean([on[a]["rms_tracking_error_m"] / base[a]["rms_tracking_error_m"] for a in on])
    print(f"RMS(y - y0) / base, mean over agents (the leaderboard's first column): adaptation on {ratio:.3f}")


if __name__ == "__main__":
    main()
