"""What the learned policy learned: its residual voltage against each feature, and one env episode.

    python examples/learning/residual_policy.py [WEIGHTS.npz] [--out docs/figures/learned_residual.png]

Panels: for each cart type (pendulum cart, bare cart), u_res (V) against the cart velocity xdot
(m/s) with every other feature 0, and against e = y - r (m) and, for the pendulum cart, theta
(rad): a Coulomb compensator would show u_res ~ +F_c/b_u sign(xdot) (friction_comp's tanh). Then
the shipped policy drives mjbench.envs.parallel_env for 5 s of the paper scenario through
ResidualPolicy.act (the env's own observations), and the episode's RMS(y - y0) is printed.
"""

import argparse
import math

import numpy as np

from mjbench.laws.learned import FEATURES, SHIPPED_WEIGHTS, load_weights

RANGES = {"e": 0.05, "theta": 0.05, "xdot": 0.3, "thetadot": 1.5, "z": 0.05}
UNITS = {"e": "m", "theta": "rad", "xdot": "m/s", "thetadot": "rad/s", "z": "m s"}


def residual(net, u_max, cart, name, values):
    """u_res (V) with the feature ``name`` at each value, the others 0."""
    index = FEATURES[cart].index(name)
    out = []
    for v in values:
        f = [0.0] * len(FEATURES[cart])
        f[index] = v * net.scales[index]
        out.append(u_max * math.tanh(net.pre_activation(f)))
    return np.array(out)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("weights", nargs="?", default=str(SHIPPED_WEIGHTS))
    parser.add_argument("--out", default="docs/figures/learned_residual.png")
    parser.add_argument("--no-episode", action="store_true")
    args = parser.parse_args()
    networks, u_max, metadata = load_weights(args.weights)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 4, figsize=(13, 5.5))
    for row, cart in enumerate(("pendulum_cart", "bare_cart")):
        names = [n for n in FEATURES[cart]]
        for col in range(4):
            ax = axes[row, col]
            if col >= len(names):
                ax.axis("off")
                continue
            name = names[col]
            values = np.linspace(-RANGES[name], RANGES[name], 201)
            ax.plot(values, residual(networks[cart], u_max, cart, name, values), color="#4c72b0")
            ax.axhline(0.0, color="0.6", lw=0.8)
            ax.set_xlabel(f"{name} ({UNITS[name]})")
            ax.set_ylabel("u_res (V)")
            ax.set_title(f"{cart}: u_res vs {name}", fontsize=9)
    fig.suptitle(f"learned residual, every other feature 0 (score {metadata.get('score', '?')})", fontsize=10)
    fig.tight_layout()
    fig.savefig(args.out, dpi=100)
    print(f"wrote {args.out}")
    if args.no_episode:
        return
    from mjbench.envs.parallel import parallel_env
    from mjbench.laws.build import make_laws
    from mjbench.laws.learned import ResidualPolicy

    env = parallel_env("paper", duration_s=5.0)
    laws = make_laws(env.scenario, "learned")
    policies = {a: ResidualPolicy(env.contexts[a], laws[a].policy.network, laws[a].policy.gain_v) for a in laws}
    observations, infos = env.reset(seed=0)
    while env.agents:
        actions = {a: np.array([policies[a].act(observations[a])]) for a in env.agents}
        observations, _, _, _, infos = env.step(actions)
    metrics = next(iter(infos.values()))["metrics"]
    print({a: round(m["rms_tracking_error_m"], 5) for a, m in metrics["agents"].items()})


if __name__ == "__main__":
    main()
