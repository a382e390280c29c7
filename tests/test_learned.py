"""The learned policy (mjbench/laws/learned.py): its algebra against independent numpy, the zero
residual as the consensus law (reference and kernel), the weights file, the PettingZoo env against
the runner, and ``mjbench train`` (mjbench/learn/).

Runs are short (3-4 s of the paper scenario) except where said.
"""

import math
import os
import subprocess
import sys

import numpy as np
import pytest

from mjbench.laws.api import Inputs
from mjbench.laws.build import agent_contexts, make_laws
from mjbench.laws.learned import (CART_TYPES, FEATURES, SHIPPED_WEIGHTS, LearnedPolicyLaw, ResidualPolicy,
                                  load_weights, n_parameters, networks_from_vector, save_weights,
                                  vector_from_networks, zero_network)
from mjbench.laws.registry import LawError, get_law, instantiate
from mjbench.runner import run_scenario
from mjbench.scenario import load_scenario

PAPER = "scenarios/paper.yaml"
SHORT = ["duration=3", "analysis.window_start_s=0.5", "leader.command.start_s=0.2", "leader.command.half_period_s=0.8"]
TEST_WEIGHTS = "tests/data/learned_test_policy.npz"  # random weights (its metadata says how they were drawn)
SERIES = ("time_s", "output_m", "reference_output_m", "angle_rad", "voltage_v")


def _random_networks(seed: int, hidden: int = 8, scale: float = 0.6):
    return networks_from_vector(np.random.default_rng(seed).normal(0.0, scale, n_parameters(hidden)), hidden)


def _numpy_voltage(context, net, gain, x, messages, leader, z):
    """u = consensus + g tanh(w2 . tanh(W1 f + b1) + b2), with numpy's matrix products (independent
    of the law's loops), and z+ (forward Euler)."""
    K1 = np.asarray(context.K1, float).reshape(-1)
    K2 = float(np.asarray(context.K2).reshape(()))
    C = np.asarray(context.C, float).reshape(-1)
    a = np.asarray(context.in_weights, float)
    k = 1.0 if context.hears_leader else 0.0
    r = (a @ np.asarray(messages, float) + (leader if context.hears_leader else 0.0)) / (a.sum() + k)
    y = C @ x
    values = {"e": y - r, "z": z, **{name: x[i] for i, name in enumerate(context.state_names)}}
    cart = "pendulum_cart" if "theta" in context.state_names else "bare_cart"
    f = np.array([values[name] for name in FEATURES[cart]]) * net.scales
    u_res = gain * np.tanh(net.w2 @ np.tanh(net.W1 @ f + net.b1) + net.b2)
    return -K1 @ x + (K1 @ C) * r - K2 * z + u_res, u_res, z + context.period_s * (y - r)


# ---------------------------------------------------------------- the algebra


def test_the_policy_is_consensus_plus_an_independent_numpy_mlp_and_bounded():
    contexts = agent_contexts(load_scenario(PAPER))
    rng = np.random.default_rng(3)
    checked = 0
    for seed in range(4):
        networks = _random_networks(seed, scale=1.5)
        for name, context in contexts.items():
            cart = "pendulum_cart" if "theta" in context.state_names else "bare_cart"
            gain = 1.7
            policy = ResidualPolicy(context, networks[cart], gain)
            z = 0.0
            for _ in range(25):
                x = rng.normal(0.0, [0.05, 0.03, 0.3, 1.0][: context.n_states] if context.n_states == 4
                               else [0.05, 0.3])
                messages = tuple(rng.normal(0.0, 0.05, len(context.in_neighbours)))
                leader = float(rng.normal(0.0, 0.05)) if context.hears_leader else None
                expect, u_res, z_next = _numpy_voltage(context, networks[cart], gain, x, messages, leader, z)
                got = policy.control(x, messages, leader)
                assert got == pytest.approx(expect, abs=1e-12, rel=0)
                assert policy.u_res == pytest.approx(u_res, abs=1e-12, rel=0)
                assert abs(policy.u_res) <= gain and policy.z == pytest.approx(z_next, abs=1e-15)
                z = policy.z
                checked += abs(u_res) > 0.05
    assert checked > 100  # the residual was exercised, not ~0


def test_zero_weights_give_exactly_zero_residual_and_the_vector_round_trips():
    contexts = agent_contexts(load_scenario(PAPER))
    for context in contexts.values():
        cart = "pendulum_cart" if "theta" in context.state_names else "bare_cart"
        policy = ResidualPolicy(context, zero_network(cart), 2.0)
        policy.control(np.array([0.01, 0.02, -0.1, 0.3][: context.n_states]), (0.02,) * len(context.in_neighbours),
                       0.03 if context.hears_leader else None)
        assert policy.u_res == 0.0
    theta = np.arange(n_parameters(), dtype=float)
    assert np.array_equal(vector_from_networks(networks_from_vector(theta)), theta)
    assert n_parameters(8) == (8 * 5 + 8 + 8 + 1) + (8 * 3 + 8 + 8 + 1)


def _run(overrides, law_settings=None, implementation="reference"):
    extra = [f"controller.implementation={implementation}"]
    if law_settings is not None:
        extra.append("controller.law_settings=" + law_settings)
    return run_scenario(load_scenario(PAPER, SHORT + overrides + extra), progress=False)


@pytest.mark.parametrize("implementation", ["reference", "fast"])
def test_with_zero_residual_weights_it_is_the_consensus_law_bit_for_bit(tmp_path, implementation):
    path = save_weights(tmp_path / "zero.npz", {c: zero_network(c) for c in CART_TYPES})
    consensus = _run(["controller.law=consensus"], implementation=implementation)
    learned = _run(["controller.law=learned"], f"{{weights: {path}}}", implementation=implementation)
    assert learned.implementation == consensus.implementation
    for name in SERIES:
        assert np.array_equal(getattr(learned.series, name), getattr(consensus.series, name), equal_nan=True), name
    # and with random weights but residual_scale 0
    scaled = _run(["controller.law=learned"], f"{{weights: {TEST_WEIGHTS}, residual_scale: 0.0}}",
                  implementation=implementation)
    assert np.array_equal(scaled.series.voltage_v, consensus.series.voltage_v)
    moved = _run(["controller.law=learned"], f"{{weights: {TEST_WEIGHTS}}}", implementation=implementation)
    assert np.abs(moved.series.voltage_v - consensus.series.voltage_v).max() > 0.05


# ---------------------------------------------------------------- the weights file


def test_bad_weights_are_one_line_errors(tmp_path):
    cls = get_law("learned")
    with pytest.raises(LawError, match="weights: no file") as missing:
        instantiate(cls, {"weights": str(tmp_path / "nope.npz")})
    assert "\n" not in str(missing.value)
    bad = tmp_path / "bad.npz"
    np.savez(bad, **{"u_max_v": np.array([1.0]), "bare_cart__W1": np.zeros((8, 4))})
    with pytest.raises(ValueError, match="lacks the array"):
        load_weights(bad)
    good = save_weights(tmp_path / "good.npz", _random_networks(0))
    with np.load(good) as data:
        arrays = dict(data)
    arrays["pendulum_cart__W1"] = np.zeros((8, 4))
    np.savez(bad, **arrays)
    with pytest.raises(LawError, match="wrong shapes") as shape:
        instantiate(cls, {"weights": str(bad)})
    assert "\n" not in str(shape.value)
    (tmp_path / "text.npz").write_text("not a zip")
    with pytest.raises(ValueError, match="not a readable"):
        load_weights(tmp_path / "text.npz")
    with pytest.raises(LawError, match="residual_scale"):
        instantiate(cls, {"residual_scale": -1.0})


def test_the_shipped_weights_load_are_small_and_make_a_paper_run():
    assert SHIPPED_WEIGHTS.is_file() and SHIPPED_WEIGHTS.stat().st_size < 1_000_000
    networks, u_max, metadata = load_weights(SHIPPED_WEIGHTS)
    for cart, features in FEATURES.items():
        net = networks[cart]
        assert net.W1.shape == (net.hidden, len(features)) and net.b1.shape == net.w2.shape == (net.hidden,)
    assert 0.0 < u_max <= 10.0 and isinstance(metadata, dict)
    law = LearnedPolicyLaw()
    assert law.weights == str(SHIPPED_WEIGHTS)
    result = run_scenario(load_scenario(PAPER, ["duration=20", "analysis.window_start_s=5", "controller.law=learned"]),
                          progress=False)
    assert result.implementation == "fast" and result.ended["state"] == "completed"
    assert not [e for e in result.events if e.kind in ("pendulum_limit", "end_stop", "cart_contact")]


# ---------------------------------------------------------------- the PettingZoo env


def test_the_policy_driving_parallel_env_is_mjbench_run_with_the_law():
    """ResidualPolicy.act on the env's own observations gives the runner's trajectory (reference
    dispatcher) bit for bit, and the kernel's."""
    pytest.importorskip("pettingzoo")
    from mjbench.envs.parallel import parallel_env

    overrides = SHORT + ["controller.law=learned", f"controller.law_settings={{weights: {TEST_WEIGHTS}}}",
                         "outputs.record_period_s=0.001"]
    scenario = load_scenario(PAPER, overrides + ["controller.implementation=reference"])
    runner = run_scenario(scenario, progress=False)
    env = parallel_env(scenario)  # message="output": each agent broadcasts its reading x = C x
    laws = make_laws(scenario)    # only for their networks and gains: the policy is built from the context
    policies = {name: ResidualPolicy(env.contexts[name], law.policy.network, law.policy.gain_v)
                for name, law in laws.items()}
    observations, infos = env.reset(seed=scenario.seed)
    while env.agents:
        actions = {agent: np.array([policies[agent].act(observations[agent])]) for agent in env.agents}
        env.report_references({agent: policies[agent].r for agent in actions})
        observations, _, _, _, infos = env.step(actions)
    ours = env.series()
    for name in SERIES:
        np.testing.assert_array_equal(getattr(ours, name), getattr(runner.series, name), err_msg=name)
    fast = run_scenario(load_scenario(PAPER, overrides + ["controller.implementation=fast"]), progress=False)
    for name in SERIES:
        np.testing.assert_array_equal(getattr(fast.series, name), getattr(runner.series, name), err_msg=name)
    assert np.abs(ours.voltage_v).max() > 0.1


# ---------------------------------------------------------------- mjbench train

TINY_SUITE = "tests/data/learned_tiny_suite.yaml"  # two 3 s train runs


def _train(out, jobs=2, generations=2, seed=3):
    pytest.importorskip("cma")
    from mjbench.learn.train import TrainConfig, prepare, train

    setup = prepare(TINY_SUITE)
    config = TrainConfig(generations=generations, population=4, seed=seed, jobs=jobs)
    return setup, config, train(setup, out, config, log=lambda line: None)


def _independent_score(setup, theta, config, tmp_path) -> float:
    """The suite objective recomputed by hand: per run, the mean over agents of RMS(y - y0) over the
    baseline's, or 10 for a failed run (pendulum limit, end stop, contact, not completed)."""
    path = save_weights(tmp_path / "rescored.npz", networks_from_vector(theta, config.hidden), config.u_max_v)
    scores = []
    for run in setup.runs:
        learned = run.law_scenario.model_copy(update={"controller": run.law_scenario.controller.model_copy(
            update={"law": "learned", "law_settings": {"weights": str(path)}})})
        ours = run_scenario(learned, progress=False)
        base = run_scenario(run.baseline_scenario, progress=False)
        failed = ours.ended["state"] != "completed" or any(
            e.kind in ("pendulum_limit", "end_stop", "cart_contact") for e in ours.events)
        if failed:
            scores.append(10.0)
            continue
        ratios = [ours.metrics["agents"][a]["rms_tracking_error_m"] / base.metrics["agents"][a]["rms_tracking_error_m"]
                  for a in ours.metrics["agents"]]
        scores.append(sum(ratios) / len(ratios))
    return sum(scores) / len(scores)


def test_a_tiny_training_writes_its_files_is_seeded_jobs_independent_resumable_and_scores_right(tmp_path):
    import yaml

    setup, config, summary = _train(tmp_path / "a", jobs=2)
    a = tmp_path / "a"
    for name in ("policy.npz", "learning_curve.png", "train.csv", "train.yaml", "candidates.npz", "state.pkl"):
        assert (a / name).is_file() and (a / name).stat().st_size > 0, name
    assert not list(a.glob("*.tmp*")) and not (a / "candidates").exists()
    record = yaml.safe_load((a / "train.yaml").read_text())
    assert record["budget"]["candidates"] == 8 and record["budget"]["runs"] == 2 * 2 + 8 * 2
    assert record["search"]["seed"] == 3 and record["finished"] and record["versions"]["cma"]
    rows = (a / "train.csv").read_text().splitlines()
    assert len(rows) == 1 + 8 and rows[0].startswith("generation,candidate,score")
    with np.load(a / "candidates.npz") as data:
        thetas, scores = data["theta"], data["score"]
    assert thetas.shape == (2, 4, n_parameters()) and np.abs(thetas).max() > 0.0
    # the policy is the best candidate, and its score is what the log says
    best = np.unravel_index(np.argmin(scores), scores.shape)
    assert summary["score"] == pytest.approx(min(float(scores.min()), summary["consensus_score"]), abs=0)
    if scores.min() < summary["consensus_score"]:
        networks, _, _ = load_weights(a / "policy.npz")
        assert np.array_equal(vector_from_networks(networks), thetas[best])
    # one logged candidate re-scored independently (runs by hand, the ratio by hand)
    g, k = 1, 2
    assert float(rows[1 + 4 * g + k].split(",")[2]) == scores[g, k]
    assert _independent_score(setup, thetas[g, k], config, tmp_path) == pytest.approx(float(scores[g, k]), rel=1e-12)
    # the same seed with another --jobs: the same candidates and scores, bit for bit
    _train(tmp_path / "b", jobs=1)
    with np.load(tmp_path / "b" / "candidates.npz") as data:
        assert np.array_equal(data["theta"], thetas) and np.array_equal(data["score"], scores)
    # one generation, then resumed to two: the same as two at once
    _train(tmp_path / "c", generations=1)
    _train(tmp_path / "c", generations=2)
    with np.load(tmp_path / "c" / "candidates.npz") as data:
        assert np.array_equal(data["theta"], thetas) and np.array_equal(data["score"], scores)
    # another seed: other candidates; another seed in the same folder: refused
    from mjbench.errors import MjbenchInputError

    with pytest.raises(MjbenchInputError, match="other arguments"):
        _train(tmp_path / "c", generations=3, seed=4)


def test_train_without_cma_is_one_line_and_exit_2(tmp_path):
    code = ("import sys; sys.modules['cma'] = None\n"
            "from mjbench.cli import main\n"
            f"sys.exit(main(['train', {TINY_SUITE!r}, '--out', {str(tmp_path / 'x')!r}]))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                          env={**os.environ, "PYTHONPATH": os.getcwd()})
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and 'pip install "mjbench[train]"' in lines[0]
    assert not (tmp_path / "x").exists()


def test_the_light_defaults_module_repeats_the_law_s_defaults():
    """mjbench/learn/defaults.py (for --help without numpy) agrees with the law and the trainer."""
    from mjbench.laws import learned
    from mjbench.learn import defaults, train

    assert (defaults.DEFAULT_HIDDEN, defaults.DEFAULT_U_MAX_V) == (learned.DEFAULT_HIDDEN, learned.DEFAULT_U_MAX_V)
    assert train.DEFAULT_GENERATIONS == defaults.DEFAULT_GENERATIONS == 40
