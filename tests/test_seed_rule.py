"""The one seed rule (mjbench/scenario/seeding.py): its draws against numpy computed here, and the
same start angles from a suite, a batch and the environments for the same seed and jitter."""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np
import pytest

from mjbench.batch import with_seed as batch_with_seed
from mjbench.scenario import load_scenario
from mjbench.scenario.seeding import with_seed
from mjbench.scenario.parts import plant_parts

REPO = Path(__file__).resolve().parents[1]
PAPER = REPO / "scenarios" / "paper.yaml"
SET = {"duration": 2, "analysis.window_start_s": 1}
# the paper's carts: agent1 and agent3 carry pendulums, agent2 is bare; start angles not all 0
ANGLES = ["platform.carts.agent1.initial_angle_rad=0.003", "platform.carts.agent3.initial_angle_rad=-0.002"]


@pytest.fixture(scope="module")
def base():
    return load_scenario(PAPER, [f"{k}={v}" for k, v in SET.items()] + ANGLES)


def _angles(scenario) -> list[float]:
    return [cart.initial_angle_rad for cart in scenario.platform.carts]


@pytest.mark.parametrize("seed, jitter", [(0, 0.01), (7, 0.002), (123456, 0.05)])
def test_the_rule_moves_each_pendulum_by_one_uniform_draw_per_cart(base, seed, jitter):
    draws = np.random.default_rng(seed).uniform(-jitter, jitter, size=3)  # agent1, agent2 (bare), agent3
    seeded = with_seed(base, seed, jitter)
    assert seeded.seed == seed
    assert _angles(seeded) == [0.003 + draws[0], 0.0, -0.002 + draws[2]]
    assert [c.pendulum for c in seeded.platform.carts] == [c.pendulum for c in base.platform.carts]
    # the bare cart's draw is taken and dropped: agent3 gets the third draw, not the second
    assert _angles(seeded)[2] != -0.002 + draws[1]


def test_no_jitter_sets_the_seed_and_leaves_the_angles(base):
    seeded = with_seed(base, 5, 0.0)
    assert seeded.seed == 5 and _angles(seeded) == _angles(base)


def test_batch_with_seed_is_the_rule_with_a_jitter_of_a_hundredth_of_a_radian(base):
    assert _angles(batch_with_seed(base, 3)) == _angles(with_seed(base, 3, 0.01))
    assert _angles(batch_with_seed(base, 3, 0.002)) == _angles(with_seed(base, 3, 0.002))
    assert batch_with_seed(base, 3).seed == 3


def _suite_angles(tmp_path: Path, seed: int, jitter: float) -> list[float]:
    from mjbench.suite.plan import load_suite_plan

    entries = ", ".join(f"{k}: {v}" for k, v in SET.items())
    carts = ", ".join(a.replace("=", ": ") for a in ANGLES)
    suite = tmp_path / "suite.yaml"
    suite.write_text(textwrap.dedent(f"""\
        name: seeds
        seeds: [{seed}]
        initial_angle_jitter_rad: {jitter}
        baseline: adaptive_off
        scenarios:
          - {{name: paper, scenario: {PAPER}, set: {{{entries}, {carts}}}}}
        laws: [adaptive_off]
        """))
    (run,) = load_suite_plan(suite, split="all").runs
    assert run.seed == seed
    return _angles(run.scenario)


def _dm_env_angles(base, seed, jitter: float, episodes: int = 1) -> list[float]:
    """The pendulum angles (rad, 0 for the bare cart) at the start of the dm_control task's last episode."""
    pytest.importorskip("dm_control")
    from mjbench.envs.dm_env_platform import PlatformPhysics, TrackingTask
    from mjbench.platform.builder import build_plant

    physics = PlatformPhysics.from_xml_string(build_plant(plant_parts(base)).to_xml())
    task = TrackingTask(base, random=seed, angle_perturbation_rad=jitter)
    for _ in range(episodes):
        task.initialize_episode(physics)  # what the environment's reset() calls
    return [physics.pendulum_angle(c.name) if c.pendulum != "none" else 0.0 for c in base.platform.carts]


def _parallel_env_angles(base, seed: int, jitter: float) -> list[float]:
    pytest.importorskip("pettingzoo")
    from mjbench.envs.parallel import parallel_env

    env = parallel_env(base, initial_angle_jitter_rad=jitter)
    env.reset(seed=seed)
    return _angles(env.episode_scenario)


@pytest.mark.parametrize("seed, jitter", [(4, 0.01), (11, 0.002)])
def test_suite_batch_and_environments_start_at_the_same_angles(tmp_path, base, seed, jitter):
    expected = _angles(with_seed(base, seed, jitter))
    assert _suite_angles(tmp_path, seed, jitter) == expected
    assert _angles(batch_with_seed(base, seed, jitter)) == expected
    assert _parallel_env_angles(base, seed, jitter) == expected
    assert _dm_env_angles(base, seed, jitter) == pytest.approx(expected, abs=1e-15)


def test_the_dm_env_draws_on_from_the_same_generator_and_keeps_a_caller_random_state(base):
    draws = np.random.default_rng(9).uniform(-0.01, 0.01, size=6)[3:]  # the second episode's draws
    assert _dm_env_angles(base, 9, 0.01, episodes=2) == pytest.approx([0.003 + draws[0], 0.0, -0.002 + draws[2]],
                                                                       abs=1e-15)
    first = np.random.RandomState(9).uniform(-0.01, 0.01, size=2)  # dm_control's: one draw per pendulum cart
    assert _dm_env_angles(base, np.random.RandomState(9), 0.01) == pytest.approx(
        [0.003 + first[0], 0.0, -0.002 + first[1]], abs=1e-15)
