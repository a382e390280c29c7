"""What the thesis reports in Sec. 2.6, asserted on the simulated paper scenario.

* adaptation on lowers RMS(y_i - y_ri) for agents 1 and 3 (agent 1 by >= 10 %, agent 3 by
  >= a third), agent 3 the most; agent 2 is nearly indistinguishable (within 10 %);
* the pendulum-angle RMS falls with adaptation for agents 1 and 3;
* ||What_1|| and ||What_3|| reach W_max and never exceed it; ||What_2|| stays small;
* at three friction levels, not one tuned point; and the regression values of
  tests/golden/paper_rms.json (regenerate: ``python tests/golden/regenerate.py``), exact on the
  MuJoCo version that made them and within a measured tolerance on any other;
* the voltages of Fig. 2.9 (500 s): no sustained saturation; agent 1's voltage amplitude
  rises only slightly with adaptation; agent 3's voltage frequency rises.

The default tests use a 150 s horizon (the first two leader switches); the full 500 s
experiment (one run of both arms, shared by the ``slow`` tests) is the ``slow`` tests'.
"""

import json
from pathlib import Path

import mujoco
import numpy as np
import pytest
from scipy.signal import welch

from mjbench.scenario import load_scenario
from mjbench.runner import comparison_arms, run_many

REPO = Path(__file__).resolve().parents[1]
GOLDEN = json.loads((REPO / "tests" / "golden" / "paper_rms.json").read_text())
W_MAX = 2.0
FRICTION_LEVELS = {"light": (0.5, 0.8), "default": (1.0, 1.4), "heavy": (1.5, 2.0)}


def assert_paper_claims(off: dict, on: dict, *, weights_reach_w_max: bool = True) -> None:
    """The Sec. 2.6 claims on the two arms' metrics. ``weights_reach_w_max=False`` leaves out
    only "||What_1|| and ||What_3|| reach W_max" (checked apart: see
    test_weights_reach_w_max_within_150_s); that they never exceed it is always checked."""
    ratio = {a: on[a]["rms_reference_error_m"] / off[a]["rms_reference_error_m"] for a in off}
    assert ratio["agent1"] <= 0.9, f"agent1 reference error improves by only {1 - ratio['agent1']:.1%}"
    assert ratio["agent3"] <= 2.0 / 3.0, f"agent3 reference error improves by only {1 - ratio['agent3']:.1%}"
    assert ratio["agent3"] < ratio["agent1"], "agent3 should improve the most"
    assert abs(ratio["agent2"] - 1.0) <= 0.10, f"agent2 changes by {ratio['agent2'] - 1:+.1%}"
    for agent in ("agent1", "agent3"):
        assert on[agent]["rms_pendulum_angle_rad"] < off[agent]["rms_pendulum_angle_rad"]
        assert on[agent]["max_weight_norm"] <= W_MAX * (1 + 1e-9)
        if weights_reach_w_max:
            assert W_MAX * 0.99 <= on[agent]["max_weight_norm"], f"{agent}: max ||What|| {on[agent]['max_weight_norm']:.3f}"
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
    """Every Sec. 2.6 claim but "the weights reach W_max", which needs more than 150 s (below)."""
    assert_paper_claims(friction_study[f"{level}/adaptive_off"], friction_study[f"{level}/adaptive_on"],
                        weights_reach_w_max=False)


# With Quanser's 2nd-order 10 Hz velocity filter (the default since issue 12) the quantization
# noise that drove the weights is much smaller, and they grow more slowly: in the 500 s
# experiment ||What_1|| reaches W_max at 145 s and ||What_3|| at 218 s (the slow test checks
# both; at light friction over 500 s they get there at 167 s and 409 s), so at the 150 s
# horizon they have not yet at light and default friction. Measured (MuJoCo 4.0.1, max
# ||What|| over 150 s, agent 1 / agent 3): light 1.72 / 0.79, default 2.00 / 1.46,
# heavy 2.00 / 2.00.
_W_MAX_NOT_YET_AT_150_S = {
    "light": "150 s too short with the 2nd-order 10 Hz filter: max ||What|| agent1 1.72, agent3 0.79 (W_max 2)",
    "default": "150 s too short with the 2nd-order 10 Hz filter: max ||What|| agent3 1.46 (W_max 2; it gets there at 218 s)",
}


@pytest.mark.parametrize(
    "level",
    [pytest.param(level, marks=pytest.mark.xfail(reason=_W_MAX_NOT_YET_AT_150_S[level], strict=False))
     if level in _W_MAX_NOT_YET_AT_150_S else level for level in FRICTION_LEVELS],
)
def test_weights_reach_w_max_within_150_s(friction_study, level):
    on = friction_study[f"{level}/adaptive_on"]
    for agent in ("agent1", "agent3"):
        assert W_MAX * 0.99 <= on[agent]["max_weight_norm"], f"{agent}: max ||What|| {on[agent]['max_weight_norm']:.3f}"


def test_more_friction_means_larger_non_adaptive_reference_error(friction_study):
    """The uncertainty the adaptive part fights is the friction: the off arm degrades with it."""
    for agent in ("agent1", "agent3"):
        errors = [friction_study[f"{level}/adaptive_off"][agent]["rms_reference_error_m"] for level in FRICTION_LEVELS]
        assert errors == sorted(errors) and errors[-1] > 1.5 * errors[0]


def golden_tolerance() -> float:
    """Exact (1e-9) on the MuJoCo that made the golden values, the measured cross-version
    tolerance on any other (tests/golden/regenerate.py says how it was measured)."""
    if GOLDEN["mujoco_version"] == mujoco.__version__:
        return GOLDEN["same_version_relative_tolerance"]
    return GOLDEN["cross_version_relative_tolerance"]


def assert_golden(horizon: str, arm: str, actual: dict) -> None:
    tolerance = golden_tolerance()
    for agent, values in GOLDEN["values"][horizon][arm].items():
        for key, value in values.items():
            if value is None:
                assert actual[agent][key] is None
            else:
                assert actual[agent][key] == pytest.approx(value, rel=tolerance), (
                    f"{horizon} {arm} {agent} {key} (golden from MuJoCo {GOLDEN['mujoco_version']}, "
                    f"this is {mujoco.__version__}, rel. tolerance {tolerance:g})")


def test_golden_tolerances_are_what_was_measured():
    """The cross-version tolerance is twice the larger of the measured chaotic spread and the
    measured change between MuJoCo versions, and wider than neither (a tightening that the
    measurements do not support, or a loosening past them, fails here)."""
    measured = [GOLDEN["spread"]["max_relative_change"]] + [m["max_relative_change"] for m in GOLDEN["measured_across_versions"]]
    assert GOLDEN["spread"]["max_relative_change"] > 0, "the spread was never measured: regenerate.py --spread 8"
    assert GOLDEN["cross_version_relative_tolerance"] == pytest.approx(2 * max(measured), abs=1e-4)
    assert GOLDEN["same_version_relative_tolerance"] <= 1e-9


@pytest.mark.parametrize("arm", ["adaptive_off", "adaptive_on"])
def test_regression_rms_150_s(friction_study, arm):
    assert_golden("short", arm, friction_study[f"default/{arm}"])


@pytest.fixture(scope="module")
def full_experiment():
    """The full 500 s paper experiment, both arms (one run shared by the slow tests)."""
    scenario = load_scenario(REPO / "scenarios" / "paper.yaml")
    return scenario, run_many(comparison_arms(scenario), jobs=2)


@pytest.mark.slow
def test_full_500_s_paper_experiment(full_experiment):
    _, results = full_experiment
    off, on = (results[arm].metrics["agents"] for arm in ("adaptive_off", "adaptive_on"))
    assert_paper_claims(off, on)
    for arm, metrics in (("adaptive_off", off), ("adaptive_on", on)):
        assert_golden("full", arm, metrics)


# --- Fig. 2.9: the voltages ------------------------------------------------------------------
# The quantities are taken on the recorded voltages (outputs.record_period_s = 10 ms: one
# applied voltage every 10 control ticks, so 100 Hz sampling, Nyquist 50 Hz) after the 10 s
# initialisation (the analysis window: adaptation is switched on at 10 s).

INITIALISATION_S = 10.0
SATURATION_LEVEL = 0.99  # |u| >= 0.99 V_max counts as at the limit
SATURATION_MAX_FRACTION = 0.01
AMPLITUDE_PERCENTILE = 95.0
AMPLITUDE_MAX_RATIO = 1.5
CENTROID_BAND_HZ = (0.05, 50.0)
CENTROID_MIN_RATIO = 1.1


def after_initialisation(time_s: np.ndarray, voltage_v: np.ndarray) -> np.ndarray:
    """The voltages recorded at t >= 10 s."""
    return voltage_v[time_s >= INITIALISATION_S]


def saturated_fraction(voltage_v: np.ndarray, limit_v: float) -> float:
    """Fraction of samples with |u| >= 0.99 limit_v (at the DAC's limit, to within 1 %)."""
    return float(np.mean(np.abs(voltage_v) >= SATURATION_LEVEL * limit_v))


def voltage_amplitude(voltage_v: np.ndarray) -> float:
    """The 95th percentile of |u| (V): the envelope of the voltage one reads off Fig. 2.9.

    Not the maximum, nor the 99th percentile: those are set by the few seconds after each of
    the seven leader switches (and sit at the 10 V clip whenever the voltage saturates), not by
    the sustained oscillation whose amplitude the thesis compares."""
    return float(np.percentile(np.abs(voltage_v), AMPLITUDE_PERCENTILE))


def spectral_centroid(voltage_v: np.ndarray, sample_period_s: float) -> float:
    """The power-weighted mean frequency (Hz) of u - mean(u) over 0.05-50 Hz.

    Welch PSD (scipy.signal.welch, Hann windows of 4096 samples = 41 s, 0.024 Hz bins);
    sum(f P(f)) / sum(P(f)) over the band. 0.05 Hz leaves out the leader's 140 s square
    wave (0.007 Hz) and the bins next to zero; 50 Hz is the recording's Nyquist rate."""
    x = voltage_v - np.mean(voltage_v)
    f, power = welch(x, fs=1.0 / sample_period_s, nperseg=4096)
    band = (f >= CENTROID_BAND_HZ[0]) & (f <= CENTROID_BAND_HZ[1])
    return float(np.sum(f[band] * power[band]) / np.sum(power[band]))


def arm_voltages(results, arm: str, agent: str) -> tuple[np.ndarray, float]:
    """An agent's voltages after the initialisation, and the record period (s)."""
    series = results[arm].series
    column = list(series.agents).index(agent)
    return after_initialisation(series.time_s, series.voltage_v[:, column]), float(series.time_s[1] - series.time_s[0])


@pytest.mark.slow
@pytest.mark.parametrize("arm", ["adaptive_off", "adaptive_on"])
def test_fig_2_9_no_sustained_voltage_saturation(full_experiment, arm):
    """Fig. 2.9 shows no agent's voltage held at the +/-10 V limits. Below 1 % of the samples
    (4.9 s of 490 s) is allowed: a clipped peak after a leader switch is not sustained
    saturation (the earlier first-order 50 Hz default gave agent 1 4-8 %)."""
    scenario, results = full_experiment
    limit = scenario.platform.motor.voltage_limit_v
    for agent in results[arm].series.agents:
        u, _ = arm_voltages(results, arm, agent)
        fraction = saturated_fraction(u, limit)
        assert fraction < SATURATION_MAX_FRACTION, f"{arm} {agent}: {fraction:.2%} of the samples at the limit"


@pytest.mark.slow
def test_fig_2_9_agent_1_voltage_amplitude_rises_slightly_with_adaptation(full_experiment):
    """Thesis: agent 1's voltage amplitude rises "slightly" once adaptation is on. The 95th
    percentile of |u| is higher with adaptation, by less than 1.5x."""
    _, results = full_experiment
    off = voltage_amplitude(arm_voltages(results, "adaptive_off", "agent1")[0])
    on = voltage_amplitude(arm_voltages(results, "adaptive_on", "agent1")[0])
    assert off < on < AMPLITUDE_MAX_RATIO * off, f"agent1 95th percentile |u|: off {off:.3f} V, on {on:.3f} V"


@pytest.mark.slow
def test_fig_2_9_agent_3_voltage_frequency_rises_with_adaptation(full_experiment):
    """Thesis: agent 3's voltage frequency rises once adaptation is on. Its spectral centroid
    is higher with adaptation, by at least 10 % (not a difference within the estimate's scatter)."""
    _, results = full_experiment
    off = spectral_centroid(*arm_voltages(results, "adaptive_off", "agent3"))
    on = spectral_centroid(*arm_voltages(results, "adaptive_on", "agent3"))
    assert on > CENTROID_MIN_RATIO * off, f"agent3 spectral centroid: off {off:.3f} Hz, on {on:.3f} Hz"


def test_on_the_nominal_plant_the_agents_follow_their_reference_models():
    """With no unmodeled effect (no friction, cable, quantization) the design model is the plant:
    y_i tracks y_ri to the ZOH discretization error and the adaptive weights barely move."""
    from mjbench.runner import run_scenario

    scenario = load_scenario(REPO / "scenarios" / "paper.yaml", ["duration=40"]).nominal()
    metrics = run_scenario(scenario, progress=False).metrics["agents"]
    for agent, values in metrics.items():
        assert values["rms_reference_error_m"] < 2e-5, agent
        assert values["max_weight_norm"] < 1e-3, agent
        # the reference models' own lag (slowest mode ~ -0.43 1/s) is what remains of y - y0
        assert 0.01 < values["rms_tracking_error_m"] < 0.06, agent
