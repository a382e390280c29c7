"""What the thesis reports in Sec. 2.6, asserted on the simulated paper scenario.

* adaptation on lowers RMS(y_i - y_ri) for agents 1 and 3 (agent 1 by >= 10 %, agent 3 by
  >= a third), agent 3 the most; agent 2 is nearly indistinguishable (within 10 %);
* the pendulum-angle RMS falls with adaptation for agents 1 and 3;
* ||What_1|| and ||What_3|| reach W_max and never exceed it; ||What_2|| stays small;
* at three friction levels, not one tuned point; and the regression values of
  tests/golden/paper_rms.json (regenerate: ``python tests/golden/regenerate.py``).

The default tests use a 150 s horizon (the first two leader switches); the full 500 s
experiment is the ``slow`` test.
"""

import json
from pathlib import Path

import mujoco
import pytest

from mjbench.scenario import load_scenario
from mjbench.sim.runner import comparison_arms, run_many

REPO = Path(__file__).resolve().parents[1]
GOLDEN = json.loads((REPO / "tests" / "golden" / "paper_rms.json").read_text())
W_MAX = 2.0
FRICTION_LEVELS = {"light": (0.5, 0.8), "default": (1.0, 1.4), "heavy": (1.5, 2.0)}


def assert_paper_claims(off: dict, on: dict) -> None:
    ratio = {a: on[a]["rms_reference_error_m"] / off[a]["rms_reference_error_m"] for a in off}
    assert ratio["agent1"] <= 0.9, f"agent1 reference error improves by only {1 - ratio['agent1']:.1%}"
    assert ratio["agent3"] <= 2.0 / 3.0, f"agent3 reference error improves by only {1 - ratio['agent3']:.1%}"
    assert ratio["agent3"] < ratio["agent1"], "agent3 should improve the most"
    assert abs(ratio["agent2"] - 1.0) <= 0.10, f"agent2 changes by {ratio['agent2'] - 1:+.1%}"
    for agent in ("agent1", "agent3"):
        assert on[agent]["rms_pendulum_angle_rad"] < off[agent]["rms_pendulum_angle_rad"]
        assert W_MAX * 0.99 <= on[agent]["max_weight_norm"] <= W_MAX * (1 + 1e-9)
    assert on["agent2"]["max_weight_norm"] < 0.05 * W_MAX
    for agent in off:
        assert off[agent]["max_weight_norm"] == 0.0  # adaptation off: weights never move


@pytest.fixture(scope="module")
def friction_study():
    base = load_scenario(REPO / "scenarios" / "paper.yaml", ["duration=150"])
    scenarios = {}
    for level, (coulomb, static) in FRICTION_LEVELS.items():
        leveled = base.model_copy(
            update={
                "uncertainty": base.uncertainty.model_copy(
                    update={"friction": base.uncertainty.friction.model_copy(update={"coulomb_n": coulomb, "static_n": static})}
                )
            }
        )
        for arm, scenario in comparison_arms(leveled).items():
            scenarios[f"{level}/{arm}"] = scenario
    results = run_many(scenarios, jobs=2)
    return {key: result.metrics["agents"] for key, result in results.items()}


@pytest.mark.parametrize("level", list(FRICTION_LEVELS))
def test_adaptation_reproduces_section_2_6_at_three_friction_levels(friction_study, level):
    assert_paper_claims(friction_study[f"{level}/adaptive_off"], friction_study[f"{level}/adaptive_on"])


def test_more_friction_means_larger_non_adaptive_reference_error(friction_study):
    """The uncertainty the adaptive part fights is the friction: the off arm degrades with it."""
    for agent in ("agent1", "agent3"):
        errors = [friction_study[f"{level}/adaptive_off"][agent]["rms_reference_error_m"] for level in FRICTION_LEVELS]
        assert errors == sorted(errors) and errors[-1] > 1.5 * errors[0]


@pytest.mark.parametrize("arm", ["adaptive_off", "adaptive_on"])
def test_regression_rms_150_s(friction_study, arm):
    assert GOLDEN["mujoco_version"] == mujoco.__version__, "golden values were made with another MuJoCo; regenerate"
    expected = GOLDEN["values"]["short"][arm]
    actual = friction_study[f"default/{arm}"]
    tolerance = GOLDEN["relative_tolerance"]
    for agent, values in expected.items():
        for key, value in values.items():
            if value is None:
                assert actual[agent][key] is None
            else:
                assert actual[agent][key] == pytest.approx(value, rel=tolerance), f"{arm} {agent} {key}"


@pytest.mark.slow
def test_full_500_s_paper_experiment():
    scenario = load_scenario(REPO / "scenarios" / "paper.yaml")
    results = run_many(comparison_arms(scenario), jobs=2)
    off, on = (results[arm].metrics["agents"] for arm in ("adaptive_off", "adaptive_on"))
    assert_paper_claims(off, on)
    tolerance = GOLDEN["relative_tolerance"]
    for arm, metrics in (("adaptive_off", off), ("adaptive_on", on)):
        for agent, values in GOLDEN["values"]["full"][arm].items():
            for key, value in values.items():
                if value is not None:
                    assert metrics[agent][key] == pytest.approx(value, rel=tolerance), f"{arm} {agent} {key}"


def test_on_the_nominal_plant_the_agents_follow_their_reference_models():
    """With no unmodeled effect (no friction, cable, quantization) the design model is the plant:
    y_i tracks y_ri to the ZOH discretization error and the adaptive weights barely move."""
    from mjbench.sim.runner import run_scenario

    scenario = load_scenario(REPO / "scenarios" / "paper.yaml", ["duration=40"]).nominal()
    metrics = run_scenario(scenario, progress=False).metrics["agents"]
    for agent, values in metrics.items():
        assert values["rms_reference_error_m"] < 2e-5, agent
        assert values["max_weight_norm"] < 1e-3, agent
        # the reference models' own lag (slowest mode ~ -0.43 1/s) is what remains of y - y0
        assert 0.01 < values["rms_tracking_error_m"] < 0.06, agent
