"""Adverse conditions (scenarios/adverse/*.yaml): each fault kind moves the metrics the expected way.

All runs: 100 s (the leader switches at 80 s), metrics over [40, 100] s while the fault is
active from 40 s, adaptation off (the faults act on the network, not on the adaptive law),
compared with the same run without the fault. Thresholds sit well above the ~2 % run-to-run
spread that floating-point-level perturbations cause in this stick-slip system
(docs/adverse.md).
"""

from pathlib import Path

import numpy as np
import pytest

from mjbench.scenario import load_scenario
from mjbench.runner import run_many, run_scenario

REPO = Path(__file__).resolve().parents[1]
COMMON = ["duration=100", "analysis.window_start_s=40", "adaptation.mode=off", "safety.on_failure=continue"]
KINDS = [
    "sensor_bias", "sensor_drift", "sensor_noise", "sensor_stuck", "sensor_dropout",
    "actuator_bias", "actuator_gain", "actuator_saturation", "actuator_deadzone",
    "link_delay", "link_loss", "link_cut", "false_reference",
]


@pytest.fixture(scope="module")
def fault_runs():
    scenarios = {"baseline": load_scenario(REPO / "scenarios" / "paper.yaml", COMMON)}
    for kind in KINDS:
        scenarios[kind] = load_scenario(REPO / "scenarios" / "adverse" / f"{kind}.yaml", COMMON)
    results = run_many(scenarios, jobs=2)
    return {name: r.metrics for name, r in results.items()}


def _ratio(runs, kind, agent, key):
    return runs[kind]["agents"][agent][key] / runs["baseline"]["agents"][agent][key]


E, R, TH = "rms_tracking_error_m", "rms_reference_error_m", "rms_pendulum_angle_rad"

EXPECTED = {
    # kind: (agent, metric, at least this ratio to the fault-free run)
    "sensor_bias": ("agent3", R, 1.3),  # the cart sits 2 cm off its reference
    "sensor_drift": ("agent1", R, 1.5),
    # 10 mrad: x1.20-1.25 over 5 noise seeds on the 2nd-order 10 Hz filter (docs/adverse.md); 3 mrad gives x1.03
    "sensor_noise": ("agent3", TH, 1.1),
    "sensor_stuck": ("agent2", R, 10.0),  # the integrator drives a cart it cannot see
    "sensor_dropout": ("agent1", TH, 1.5),  # 93 %: x2.2-4.9 over 5 seeds and a perturbed start
    "actuator_bias": ("agent2", R, 1.3),
    "actuator_gain": ("agent3", R, 1.3),
    "actuator_saturation": ("agent1", R, 1.5),  # 1 V: the pendulum falls, x22
    "actuator_deadzone": ("agent3", R, 1.15),  # like extra stiction
    "link_delay": ("agent2", E, 1.1),  # its reference lags the leader more
    "link_loss": ("agent3", E, 1.1),
    "link_cut": ("agent1", E, 2.0),  # agent 1 misses the leader's switch at 80 s
    "false_reference": ("agent2", E, 1.2),  # agent 2 follows the lie
}


@pytest.mark.parametrize("kind", KINDS)
def test_each_fault_kind_degrades_the_expected_metric(fault_runs, kind):
    agent, key, at_least = EXPECTED[kind]
    ratio = _ratio(fault_runs, kind, agent, key)
    assert ratio >= at_least, f"{kind}: {agent} {key} changed by x{ratio:.3f}, expected >= x{at_least}"
    events = [(e["kind"], e["time_s"]) for e in fault_runs[kind]["events"]]
    assert ("fault_start", 40.0) in events


def test_faults_on_the_reference_leave_reference_tracking_alone(fault_runs):
    """A delayed or false message changes what agent 2 follows, not how well it follows it."""
    for kind in ("link_delay", "false_reference"):
        assert _ratio(fault_runs, kind, "agent2", R) < 1.1


def test_saturation_caps_the_applied_voltage(fault_runs):
    """The cap (1 V, below the fault-free run's 90th percentile of |u|, 1.29 V) acts, and it takes
    the authority agent 1 needs: its pendulum falls soon after the cap starts at 40 s."""
    cap = load_scenario(REPO / "scenarios" / "adverse" / "actuator_saturation.yaml").faults[0].limit_v
    assert fault_runs["actuator_saturation"]["agents"]["agent1"]["max_abs_voltage_v"] <= cap + 1e-12
    assert fault_runs["baseline"]["agents"]["agent1"]["max_abs_voltage_v"] > cap
    falls = [e["time_s"] for e in fault_runs["actuator_saturation"]["events"]
             if e["kind"] == "pendulum_limit" and e.get("agent") == "agent1"]
    assert falls and 40.0 < falls[0] < 45.0


def test_a_stuck_encoder_ends_in_a_collision_that_is_reported(fault_runs):
    kinds = {e["kind"] for e in fault_runs["sensor_stuck"]["events"]}
    assert "cart_contact" in kinds


def test_on_failure_stop_ends_the_run_cleanly_at_the_failure():
    overrides = ["duration=20", "faults=[{kind: actuator_gain, agent: agent3, gain: 0.0, start_s: 12}]"]
    stopped = run_scenario(load_scenario(REPO / "scenarios" / "paper.yaml", overrides + ["safety.on_failure=stop"]), progress=False)
    assert stopped.ended["state"] == "stopped" and "pendulum_limit agent3" in stopped.ended["reason"]
    assert 12.0 < stopped.ended["time_s"] < 14.0 and stopped.series.time_s[-1] <= stopped.ended["time_s"]
    assert stopped.metrics["window_s"][1] <= stopped.ended["time_s"]
    go_on = run_scenario(load_scenario(REPO / "scenarios" / "paper.yaml", overrides), progress=False)
    assert go_on.ended["state"] == "completed" and go_on.series.time_s[-1] > 19.9
    assert any(e.kind == "pendulum_limit" and e.agent == "agent3" for e in go_on.events)


def test_same_seed_same_bits_other_seed_other_noise():
    faults = (
        "faults=[{kind: sensor_noise, agent: agent1, channel: angle, std: 0.001, start_s: 1},"
        " {kind: link_loss, sender: agent1, receiver: agent2, probability: 0.5, start_s: 1}]"
    )
    base = ["duration=4", "analysis.window_start_s=1", faults]
    a = run_scenario(load_scenario(REPO / "scenarios" / "paper.yaml", base), progress=False)
    b = run_scenario(load_scenario(REPO / "scenarios" / "paper.yaml", base), progress=False)
    c = run_scenario(load_scenario(REPO / "scenarios" / "paper.yaml", base + ["seed=7"]), progress=False)
    assert a.metrics == b.metrics
    for field in ("output_m", "voltage_v", "weight_norm", "reference_output_m"):
        assert np.array_equal(getattr(a.series, field), getattr(b.series, field))
    assert not np.array_equal(a.series.voltage_v, c.series.voltage_v)


def test_cli_reports_a_stopped_run_with_exit_code_3(tmp_path):
    import subprocess
    import sys

    result = subprocess.run(
        [sys.executable, "-m", "mjbench.cli", "run", "scenarios/paper.yaml", "--out", str(tmp_path / "run"),
         "--set", "duration=14", "--set", "faults=[{kind: actuator_gain, agent: agent3, gain: 0.0, start_s: 12}]",
         "--set", "safety.on_failure=stop"],
        cwd=REPO, capture_output=True, text=True,
    )
    assert result.returncode == 3, result.stderr
    import json
    import re

    # agent 3's motor dies at 12 s: its pendulum passes the 20 deg limit a fraction of a second later
    stopped = re.search(r"run stopped at t = ([0-9.]+)", result.stdout)
    assert stopped and "pendulum_limit" in result.stdout, result.stdout
    assert 12.0 < float(stopped.group(1)) < 13.0
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["ended"]["state"] == "stopped"
