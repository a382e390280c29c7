"""The learning environments (optional extra ``envs``): the PettingZoo ParallelEnv of the carts,
the Gymnasium wrapper of the dm_control environment, and a law wrapped as a policy.

Skipped without pettingzoo / gymnasium. What is checked: PettingZoo's own API and seeding tests;
Gymnasium's env checker; the information limit (an agent's observation is its law's inputs and
nothing else); a cut link freezes the message; a monitor failure ends the episode for every agent;
the MCAP log reads back; the thesis law driven through the environment gives the trajectory of
the runner bit for bit (with random faults too); the return is the metrics' formula.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pettingzoo")
pytest.importorskip("gymnasium")

from pettingzoo.test import parallel_api_test, parallel_seed_test, seed_test  # noqa: E402
from pettingzoo.utils import parallel_to_aec  # noqa: E402

from mjbench.envs.gymnasium_env import GymnasiumEnv  # noqa: E402
from mjbench.envs.parallel import parallel_env, with_seed  # noqa: E402
from mjbench.envs.policy import LawPolicy, run_episode  # noqa: E402
from mjbench.runner import run_scenario  # noqa: E402
from mjbench.scenario import load_scenario  # noqa: E402

SHORT = ["duration=1.5", "analysis.window_start_s=0.5"]
# the leader moves from t = 0 (the paper's square wave starts at 10 s), adaptation on at 0.5 s
MOVING = ["leader.command.start_s=0.0", "adaptation.switch_time_s=0.5", "analysis.window_start_s=0.0"]
RANDOM_FAULTS = ("faults=[{kind: sensor_noise, agent: agent3, channel: angle, std: 0.002, start_s: 0.2},"
                 " {kind: link_loss, sender: agent1, receiver: agent2, probability: 0.3, start_s: 0.1},"
                 " {kind: actuator_gain, agent: agent1, gain: 0.8, start_s: 0.3, end_s: 1.0}]")


@pytest.fixture(scope="module")
def short():
    return load_scenario("paper", SHORT)


def zeros(env):
    return {agent: np.zeros(env.action_space(agent).shape) for agent in env.agents}


# ---------------------------------------------------------------- PettingZoo's own tests


def test_parallel_api(short):
    parallel_api_test(parallel_env(short), num_cycles=1000)
    parallel_api_test(parallel_env(short, message="action", pad=True, global_state=True), num_cycles=300)


def test_seeding(short):
    parallel_seed_test(lambda: parallel_env(short, initial_angle_jitter_rad=0.002), num_cycles=300)
    seed_test(lambda: parallel_to_aec(parallel_env(short)), num_cycles=100)


def test_seed_sets_the_random_faults_and_the_suite_jitter():
    scenario = load_scenario("paper", SHORT + [RANDOM_FAULTS])

    def angles(seed):
        env = parallel_env(scenario, initial_angle_jitter_rad=0.002)
        obs, infos = env.reset(seed=seed)
        assert infos["agent3"]["seed"] == seed
        trace = []
        for _ in range(400):
            obs, *_ = env.step(zeros(env))
            trace.append(obs["agent3"][1])  # agent3's angle reading: noisy from 0.2 s
        return np.array(trace), env.episode_scenario

    a, scenario_a = angles(7)
    b, _ = angles(7)
    c, _ = angles(8)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    # the same episode scenario as `mjbench suite` makes for that seed and jitter
    from mjbench.suite.plan import with_seed as suite_with_seed

    assert scenario_a == suite_with_seed(scenario, 7, 0.002) == with_seed(scenario, 7, 0.002)
    # reset() without a seed continues with the next one
    env = parallel_env(scenario)
    assert env.reset(seed=3)[1]["agent1"]["seed"] == 3
    assert env.reset()[1]["agent1"]["seed"] == 4


def test_gymnasium_wrapper_passes_check_env(short):
    from gymnasium.utils.env_checker import check_env

    for env in (GymnasiumEnv(short), GymnasiumEnv(short, random_start=True), GymnasiumEnv(short, flatten=False)):
        check_env(env, skip_render_check=True)
    env = GymnasiumEnv("paper", duration_s=0.05)
    obs, info = env.reset(seed=0)
    assert obs.shape == (11,) and env.observation_keys[-1] == "leader_output"
    steps, truncated = 0, False
    while not truncated:
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        steps += 1
        assert not terminated and reward <= 0.0
    assert steps == 50 and info["t"] == pytest.approx(0.05)


# ---------------------------------------------------------------- what an agent sees


def test_observation_is_the_law_inputs_only():
    scenario = load_scenario("paper", SHORT + MOVING)
    env = parallel_env(scenario, global_state=True)
    # chain: leader -> agent1 -> agent2 -> agent3; only agent1 hears the leader
    assert env.observation_layout("agent1") == ("x", "theta", "xdot", "thetadot", "y0")
    assert env.observation_layout("agent2") == ("x", "xdot", "message:agent1")
    assert env.observation_layout("agent3") == ("x", "theta", "xdot", "thetadot", "message:agent2")
    assert [env.observation_space(a).shape for a in env.possible_agents] == [(5,), (3,), (5,)]

    def episode(agent1_volts):
        env = parallel_env(scenario, global_state=True)
        obs, infos = env.reset(seed=0)
        rows = []
        for _ in range(300):
            actions = zeros(env)
            actions["agent1"] = np.array([agent1_volts])
            obs, _, _, _, infos = env.step(actions)
            y0 = infos["agent1"]["global_state"][1]
            assert obs["agent1"][-1] == y0  # agent1 hears the leader, now
            assert infos["agent1"]["global_state_used"] is True
            rows.append({a: o.copy() for a, o in obs.items()})
        return rows

    still, pushed = episode(0.0), episode(3.0)
    # agent3's observation does not change when a non-neighbour (agent1) does something else
    assert all(np.array_equal(a["agent3"], b["agent3"]) for a, b in zip(still, pushed))
    assert not np.array_equal(still[-1]["agent1"], pushed[-1]["agent1"])
    assert still[-1]["agent2"][2] != pushed[-1]["agent2"][2]  # agent2 hears agent1 (its position, one tick late)
    assert still[-1]["agent1"][-1] != 0.0  # y0 moves
    # without the global state: no state(), the info says so and holds nothing of the others
    env = parallel_env(scenario)
    _, infos = env.reset(seed=0)
    assert set(infos["agent3"]) == {"t", "global_state_used", "seed"} and infos["agent3"]["global_state_used"] is False
    with pytest.raises(RuntimeError, match="global_state=True"):
        env.state()
    _, _, _, _, infos = env.step(zeros(env))
    assert set(infos["agent2"]) == {"t", "global_state_used", "events"}


def test_a_cut_link_freezes_the_message():
    cut = "faults=[{kind: link_cut, sender: agent1, receiver: agent2, start_s: 0.2, end_s: 0.6}]"
    # agent1's pendulum falls under the push: not a failure here (the monitor test is below)
    env = parallel_env(load_scenario("paper", SHORT + [cut, "safety.failures=[nonfinite]"]))
    obs, infos = env.reset(seed=0)
    heard, position, times = [], [], []
    for _ in range(800):
        actions = zeros(env)
        actions["agent1"] = np.array([2.0])  # agent1 moves: its broadcast position changes
        obs, _, _, _, infos = env.step(actions)
        heard.append(obs["agent2"][2])
        position.append(obs["agent1"][0])
        times.append(infos["agent2"]["t"])
    heard, position, times = map(np.array, (heard, position, times))
    during = (times >= 0.2 - 1e-9) & (times < 0.6 - 1e-9)
    assert np.all(heard[during] == heard[during][0])  # held
    k = int(np.argmax(during))
    assert heard[during][0] == position[k - 2]  # the last message delivered: agent1's reading of the tick before
    assert np.ptp(position[during]) > 1e-3  # while agent1 moved
    after = times > 0.61
    assert np.array_equal(heard[after][1:], position[np.flatnonzero(after)[1:] - 1])  # delivered again, one tick late


def test_a_monitor_failure_ends_the_episode_for_every_agent(short):
    env = parallel_env(short, failure_penalty=2.0)
    env.reset(seed=0)
    for step in range(1500):
        actions = zeros(env)
        actions["agent3"] = np.array([10.0])  # agent3 drives its pendulum over
        obs, rewards, terminations, truncations, infos = env.step(actions)
        if any(terminations.values()):
            break
    assert all(terminations.values()) and not any(truncations.values()) and env.agents == []
    assert all(r <= -2.0 for r in rewards.values())
    ended = infos["agent1"]["ended"]
    assert ended["state"] == "stopped" and "pendulum_limit agent3" in ended["reason"]
    assert any(e["kind"] == "pendulum_limit" and e["agent"] == "agent3" for e in infos["agent2"]["events"])
    assert step < 1000
    with pytest.raises(RuntimeError, match="reset"):
        env.step(zeros(env))


def test_the_mcap_log_reads_back(tmp_path, short):
    from mjbench.io.replay import read_log

    env = parallel_env(short, log=tmp_path, message="action", global_state=True)
    result = run_episode(env, LawPolicy(env, "thesis"), seed=0)
    env.reset(seed=1)
    env.step(zeros(env))
    env.close()  # the second, unfinished episode's log is closed too
    first = read_log(tmp_path / "episode_0000.mcap")
    assert first.finalized and first.end["state"] == "completed"
    assert first.series.time_s.size == 150 and first.metadata["law"] == "external_policy"
    assert '"global_state_used": true' in first.metadata["law_settings"]
    np.testing.assert_array_equal(first.series.output_m[:, 0][:5], first.states.qpos[:5, 0])  # y_1 is qpos[slide]
    m = result["metrics"]["agents"]["agent3"]
    assert first.metrics()["agents"]["agent3"]["rms_tracking_error_m"] == pytest.approx(m["rms_tracking_error_m"], rel=1e-12)
    second = read_log(tmp_path / "episode_0001.mcap")
    assert second.finalized and second.end["state"] == "stopped"


# ---------------------------------------------------------------- a law as a policy


@pytest.mark.parametrize("faults", [(), (RANDOM_FAULTS,)], ids=["plain", "random_faults"])
def test_the_thesis_law_through_the_env_is_the_runner(faults):
    """The wrapped thesis law, fed the same things in the same order, gives `mjbench run`'s
    trajectory bit for bit (reference dispatcher; the compiled one to 1e-9)."""
    # recorded every tick (the default is 10 ms), so that the metrics and the rewards see the same samples
    overrides = ["duration=2", "controller.implementation=reference", "outputs.record_period_s=0.001"] + MOVING + list(faults)
    scenario = load_scenario("paper", overrides)
    runner = run_scenario(scenario, progress=False)
    env = parallel_env(scenario, message="action", energy_weight=0.01)
    result = run_episode(env, LawPolicy(env, "thesis"))
    ours = env.series()
    for name in ("time_s", "output_m", "reference_output_m", "leader_output_m", "angle_rad", "voltage_v"):
        np.testing.assert_array_equal(getattr(ours, name), getattr(runner.series, name), err_msg=name)
    for agent, theirs in runner.metrics["agents"].items():
        mine = result["metrics"]["agents"][agent]
        for key in ("rms_tracking_error_m", "rms_reference_error_m", "control_energy_v2_s", "max_abs_voltage_v"):
            assert mine[key] == theirs[key], (agent, key)
        # the return is the metrics' formula, up to one tick at each end of the window
        t0, t1 = runner.metrics["window_s"]
        expected = -(t1 - t0) * theirs["rms_tracking_error_m"] ** 2 - 0.01 * theirs["control_energy_v2_s"]
        assert result["returns"][agent] == pytest.approx(expected, rel=2e-3), agent
    assert result["metrics"]["learning_env"]["global_state_used"] is False
    if not faults:
        fast = run_scenario(load_scenario("paper", overrides[:1] + overrides[2:]), progress=False)  # auto: the C kernel
        np.testing.assert_allclose(ours.output_m, fast.series.output_m, rtol=0, atol=1e-9)


def test_law_policy_refuses_what_it_cannot_wrap(short):
    with pytest.raises(ValueError, match="message='action'"):
        LawPolicy(parallel_env(short), "thesis")
    with pytest.raises(ValueError, match="centralized"):
        LawPolicy(parallel_env(short, message="action"), "lqr_centralized")
