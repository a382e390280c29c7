"""``mjbench run``, ``compare`` and ``design`` on short horizons: files, schema, bad input."""

import json
import re
import subprocess
import sys

import numpy as np
import pytest
from mjbench.scenario.parts import communication_graph, gain_settings, plant_parts

SHORT = ["--set", "duration=12", "--set", "analysis.window_start_s=2"]


def _run(*args, cwd):
    return subprocess.run([sys.executable, "-m", "mjbench.cli", *args], cwd=cwd, capture_output=True, text=True)


def test_run_writes_the_metrics_object_and_time_series(tmp_path, repo_root):
    out = tmp_path / "run"
    result = _run("run", "scenarios/paper.yaml", "--out", str(out), *SHORT, cwd=repo_root)
    assert result.returncode == 0, result.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["window_s"] == [2.0, 12.0]
    assert set(metrics["agents"]) == {"agent1", "agent2", "agent3"}
    for name, values in metrics["agents"].items():
        assert set(values) == {
            "rms_tracking_error_m", "rms_reference_error_m", "rms_pendulum_angle_rad", "max_abs_voltage_v", "max_weight_norm",
            "control_energy_v2_s", "saturated_fraction",
        }
        assert (values["rms_pendulum_angle_rad"] is None) == (name == "agent2")
    series = np.load(out / "timeseries.npz")
    assert series["time_s"][-1] > 11.9 and series["output_m"].shape[1] == 3
    # metrics.json is recomputable from the stored time series (independent RMS)
    t = series["time_s"]
    window = (t >= 2.0 - 1e-9) & (t <= 12.0 + 1e-9)
    e = series["output_m"][window, 1] - series["leader_output_m"][window]
    assert np.sqrt(np.mean(e**2)) == metrics["agents"]["agent2"]["rms_tracking_error_m"]
    for k, name in enumerate(("agent1", "agent2", "agent3")):  # energy and saturation, recomputed
        u = series["voltage_v"][window, k]
        assert metrics["agents"][name]["control_energy_v2_s"] == pytest.approx(float(np.sum(u * u)) * 0.01, rel=1e-12)
        assert metrics["agents"][name]["saturated_fraction"] == float(np.count_nonzero(np.abs(u) >= 10.0 - 1e-9)) / u.size
    assert metrics["law"]["name"] == "thesis" and metrics["law"]["fields"]["agent1"]["W_max"]["final"] == 2.0
    design = json.loads((out / "design.json").read_text())
    assert design["violations"] == [] and design["rho_FA"] == 0.0
    # a clean run says nothing on stderr, except the one line naming the fallback where no C
    # compiler builds the fast controller; stdout ends with the one-line summary of what it wrote
    assert "Traceback" not in result.stderr
    assert result.stderr == "" or re.fullmatch(
        r"mjbench: the compiled controller is not available, using the reference one \(.+\)\n", result.stderr
    ), result.stderr
    summary = result.stdout.splitlines()[-1]
    assert re.fullmatch(
        rf"12000 steps in [0-9]+\.[0-9] s; wrote {re.escape(str(out))}/metrics\.json, timeseries\.npz, design\.json, "
        rf"run\.mcap and 7 figures in {re.escape(str(out))}/figures", summary
    ), summary
    assert len(list((out / "figures").glob("*.png"))) == 7


def test_compare_writes_both_arms(tmp_path, repo_root):
    out = tmp_path / "cmp"
    result = _run("compare", "scenarios/paper.yaml", "--out", str(out), *SHORT, cwd=repo_root)
    assert result.returncode == 0, result.stderr
    comparison = json.loads((out / "comparison.json").read_text())
    assert set(comparison) == {"arms"} and set(comparison["arms"]) == {"adaptive_off", "adaptive_on"}
    off, on = comparison["arms"]["adaptive_off"], comparison["arms"]["adaptive_on"]
    assert off["agents"]["agent1"]["max_weight_norm"] == 0.0 and on["agents"]["agent1"]["max_weight_norm"] > 0.0
    assert "on/off" in result.stdout and "agent3" in result.stdout


def test_design_prints_the_checks_and_refuses_bad_designs(tmp_path, repo_root):
    result = _run("design", "scenarios/paper.yaml", cwd=repo_root)
    assert result.returncode == 0 and "gamma = 1.000000" in result.stdout and "all checks pass" in result.stdout
    bad = ["--set", "controller.agents={agent2: {K1: [-5.0, 1.0], K2: 1.0, gamma_w: [5, 5, 5]}}"]
    result = _run("design", "scenarios/paper.yaml", *bad, cwd=repo_root)
    assert result.returncode == 1, result.stderr
    assert "VIOLATED" in result.stdout and "agent2: A_f is not Hurwitz" in result.stdout and "gamma = inf" in result.stdout
    out = tmp_path / "refused"
    result = _run("run", "scenarios/paper.yaml", "--out", str(out), *SHORT, *bad, cwd=repo_root)
    assert result.returncode == 2 and "fails its design checks" in result.stderr and "design.force" in result.stderr
    assert not out.exists()


def test_bad_run_input_exits_2_and_writes_nothing(tmp_path, repo_root):
    out = tmp_path / "bad"
    for override in ["adaptation.mode=sometimes", "graph.preset=star", "leader.command.kind=triangle", "duration=-5"]:
        result = _run("run", "scenarios/paper.yaml", "--out", str(out), "--set", override, cwd=repo_root)
        assert result.returncode == 2, (override, result.stderr)
        assert "Traceback" not in result.stderr and len(result.stderr.strip().splitlines()) == 1
        assert not out.exists()


def test_lqr_gains_for_a_custom_pendulum_pass_the_design_checks(repo_root):
    from mjbench.control.network_setup import agent_setups, design_report
    from mjbench.scenario import load_scenario_text

    text = """
platform:
  carts:
    - {name: a, position_m: -0.2, pendulum: {mass_kg: 0.2, length_m: 0.5, inertia_about_com_kg_m2: 0.0041667}}
    - {name: b, position_m: 0.2, pendulum: none}
controller: {gains: lqr}
"""
    scenario = load_scenario_text(text)
    report = design_report(communication_graph(scenario), plant_parts(scenario), gain_settings(scenario))
    assert report.violations() == []
    setups = agent_setups(plant_parts(scenario), gain_settings(scenario))
    assert len(setups["a"].gains.k1_row) == 4 and len(setups["b"].gains.k1_row) == 2


def test_thesis_gains_refuse_a_custom_pendulum(repo_root):
    import pytest

    from mjbench.control.network_setup import agent_setups
    from mjbench.errors import MjbenchInputError
    from mjbench.scenario import load_scenario_text

    text = "platform: {carts: [{name: a, position_m: 0, pendulum: {mass_kg: 0.2, length_m: 0.5, inertia_about_com_kg_m2: 0.004}}]}"
    with pytest.raises(MjbenchInputError, match="controller.gains: lqr"):
        agent_setups(plant_parts(load_scenario_text(text)), gain_settings(load_scenario_text(text)))


def _stderr_on_a_terminal(args, cwd) -> tuple[int, str]:
    """Run ``mjbench ARGS`` with stderr on a pseudo-terminal (stdout piped); returns (rc, what the terminal got)."""
    import fcntl
    import os
    import pty
    import struct
    import termios

    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 120, 0, 0))  # a new pty is 0 x 0
    process = subprocess.Popen([sys.executable, "-m", "mjbench.cli", *args], cwd=cwd, stdout=subprocess.DEVNULL,
                               stderr=slave, stdin=subprocess.DEVNULL)
    os.close(slave)
    chunks = []
    while True:
        try:
            chunk = os.read(master, 65536)
        except OSError:  # the terminal closed: every writer has exited
            break
        if not chunk:
            break
        chunks.append(chunk)
    os.close(master)
    return process.wait(timeout=120), b"".join(chunks).decode("utf-8", "replace")


@pytest.mark.slow  # two compares on the reference path (18 s): -n 2 starts it early
def test_compare_shows_one_progress_bar_per_arm_on_a_terminal_and_none_in_a_pipe(tmp_path, repo_root):
    args = ["compare", "scenarios/paper.yaml", "--set", "duration=6", "--set", "analysis.window_start_s=1",
            "--set", "controller.implementation=reference"]  # the reference path: slow enough for the bar to refresh
    rc, terminal = _stderr_on_a_terminal([*args, "--out", str(tmp_path / "tty")], repo_root)
    assert rc == 0, terminal
    assert "adaptive_off:" in terminal and "adaptive_on:" in terminal and "step/s" in terminal
    piped = _run(*args, "--out", str(tmp_path / "pipe"), cwd=repo_root)
    assert piped.returncode == 0 and "step/s" not in piped.stderr and "adaptive_off:" not in piped.stderr
