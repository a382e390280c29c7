"""The readable reference law over a paper-length run, against the compiled kernel.

The golden and claims tests run ``controller.implementation: auto``, which picks the compiled
kernel, so without this module the Python reference law (mjbench.control.agent_law, the oracle)
never runs a paper-length scenario in the suite. Here it runs the 150 s set-up of
tests/test_paper_claims.py (scenarios/paper.yaml, duration 150 s, adaptation off and on, the
encoders and filters of the claims), and a small W_max (0.5, ideal sensors) that keeps the
projection and the W_max guard acting for most of the 150 s; the compiled kernel runs the same.

The two must give the same metrics **bit for bit**: both compute the per-tick products in one
fixed order (mjbench/control/ordered.py, kernel.c ``dot``/``matvec``/``vecmat``), so no CPU's
BLAS can come between them. (Before issue 13 the kernel copied OpenBLAS's SkylakeX order: on an
AMD EPYC the voltages differed by one ulp at step 894, the quantizer made that a whole encoder
count, stick-slip spread it, and these metrics ended up to 2.3 % apart.) The reference law must
also give the Sec. 2.6 directions on its own.
"""

from pathlib import Path

import pytest
from fast_path import fast_path_or_skip

from mjbench.scenario import load_scenario
from mjbench.runner import comparison_arms, run_many

fast_path_or_skip("the comparison needs the compiled controller")

REPO = Path(__file__).resolve().parents[1]
W_MAX = 2.0


def _scenarios(implementation: str) -> dict:
    """paper.yaml over 150 s at the default friction (1.0 / 1.4 N), as tests/test_paper_claims.py."""
    common = ["duration=150", f"controller.implementation={implementation}"]
    base = load_scenario(REPO / "scenarios" / "paper.yaml", common)
    scenarios = {f"encoders/{arm}": s for arm, s in comparison_arms(base).items()}
    small = load_scenario(REPO / "scenarios" / "paper.yaml", common + ["sensors.ideal=true", "controller.w_max=0.5"])
    scenarios["ideal_small_w_max/adaptive_on"] = comparison_arms(small)["adaptive_on"]
    return scenarios


@pytest.fixture(scope="module")
def both_implementations():
    return run_many(_scenarios("reference"), jobs=2), run_many(_scenarios("fast"), jobs=2)


@pytest.mark.slow
@pytest.mark.parametrize("key", ["encoders/adaptive_off", "encoders/adaptive_on", "ideal_small_w_max/adaptive_on"])
def test_reference_law_gives_the_kernel_s_metrics_bit_for_bit(both_implementations, key):
    reference, fast = both_implementations
    ref, got = reference[key], fast[key]
    assert ref.implementation == "reference" and got.implementation == "fast"
    assert ref.metrics == got.metrics
    if key.startswith("ideal_small_w_max"):
        for agent in ("agent1", "agent3"):  # the projection and the guard acted
            assert ref.metrics["agents"][agent]["max_weight_norm"] == pytest.approx(0.5, rel=1e-9)


@pytest.mark.slow
def test_reference_law_reproduces_the_section_2_6_direction(both_implementations):
    """The reference law itself (not only the kernel), on the claims' set-up: agents 1 and 3
    improve (agent 1 by >= 10 %, agent 3 by >= a third), agent 3 the most, agent 2 within 10 %,
    the pendulums steadier, ||What|| never above W_max."""
    reference, _ = both_implementations
    off = reference["encoders/adaptive_off"].metrics["agents"]
    on = reference["encoders/adaptive_on"].metrics["agents"]
    ratio = {a: on[a]["rms_reference_error_m"] / off[a]["rms_reference_error_m"] for a in off}
    assert ratio["agent3"] <= 2.0 / 3.0 and ratio["agent1"] <= 0.9 and ratio["agent3"] < ratio["agent1"]
    assert abs(ratio["agent2"] - 1.0) <= 0.10
    for agent in ("agent1", "agent3"):
        assert on[agent]["rms_pendulum_angle_rad"] < off[agent]["rms_pendulum_angle_rad"]
        assert on[agent]["max_weight_norm"] <= W_MAX * (1 + 1e-12)
