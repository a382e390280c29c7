"""Thesis Chapter 3 examples (Sec. 3.3 and 3.6), reproduced to the digits printed.

Scenarios: scenarios/network/thesis_*.yaml (the Fig. 3.1 tree). Each number below is printed in
the thesis text; the simulation must reach it (exact integrator, long enough to settle) and the
closed forms must give it exactly.
"""

import argparse
import json
from pathlib import Path

import numpy as np
import pytest

from mjbench.network import theory
from mjbench.network.cli import failed_checks, register_network_command
from mjbench.network.loader import load_network_scenario
from mjbench.network.run import run_network

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios" / "network"


def _run(name, overrides=()):
    return run_network(load_network_scenario(SCENARIOS / name, overrides))


@pytest.fixture(scope="module")
def fig37():
    return _run("thesis_fig37_driver5.yaml")


@pytest.fixture(scope="module")
def fig39():
    return _run("thesis_fig39_driver9.yaml")


def _values(mapping, nodes):
    return [mapping[str(v)] for v in nodes]


def test_fig31_tree_has_the_shape_the_examples_fix():
    run = _run("thesis_fig37_driver5.yaml", ["output.samples=2", "duration_s=1"])
    g = run.system.graph
    assert g.n == 16 and g.is_tree
    path = g.shortest_path(g.index(9), g.index(16))
    assert [g.labels[i] for i in path] == [9, 5, 4, 2, 16]


def test_sec33_divergence_without_control():
    """Fig. 3.3: node 16 misbehaves, w = 1 + sin t, no control: the average grows as (3.6)."""
    run = _run("thesis_fig33_no_control.yaml")
    traj, rep = run.trajectory, run.report["uncontrolled"]
    x0 = traj.x[0]
    assert np.all(np.abs(x0) <= 1.0)  # "initial points between -1 and 1"
    t = traj.t
    predicted = x0.mean() + (t + 1.0 - np.cos(t)) / 16.0  # (3.6) with int_0^t (1 + sin) = t + 1 - cos t
    np.testing.assert_allclose(traj.x.mean(axis=1), predicted, atol=1e-10)
    assert rep["average_max_difference"] < 1e-10
    # unbounded: every agent ends far above where it started, and keeps rising
    assert traj.x[-1].min() > 5.0 > traj.x[0].max() + 3.0
    half = len(t) // 2
    assert traj.x[-1].mean() - traj.x[half].mean() == pytest.approx(
        (t[-1] - t[half] - np.cos(t[-1]) + np.cos(t[half])) / 16.0, abs=1e-10)
    # while the disagreement stays bounded
    assert rep["spread_max_last_half"] < 3.0
    assert run.steady_state["theorem1"] is None and run.steady_state["max_deviation"] is None


def test_sec36_boundedness_with_driver_4():
    """Fig. 3.5: driver 4, c = 5, w = 1 + sin t: every trajectory bounded (Lemma 1, Remark 1)."""
    run = _run("thesis_fig35_driver4_bounded.yaml")
    assert run.report["lemma1"]["hurwitz"]
    x = run.trajectory.x
    assert np.abs(x).max() < 10.0
    late = x[len(x) // 2:]
    # after the transient the agents oscillate around Theorem 1 at the mean input (c = 5, w = 1)
    x_mean, _ = theory.theorem1(run.system, 5.0, 1.0)
    np.testing.assert_allclose(late.mean(axis=0), x_mean, atol=0.01)
    assert x_mean[run.system.graph.index(16)] == pytest.approx(7.0)  # c + d_G(4, 16) * 1
    # the exact periodic steady state matches the simulation, and Corollary 1's bound holds
    assert run.report["periodic_steady_state"]["max_difference_last_10pct"] < 1e-8
    assert run.report["corollary1"]["bound_holds"]
    assert not failed_checks(run)


def test_fig37_driver5_gives_20_15_10_5(fig37):
    st = fig37.steady_state
    groups = {20: [16, 8, 10, 12, 15], 15: [2, 3, 7, 11], 10: [4, 1, 6, 14], 5: [5, 9, 13]}
    for value, nodes in groups.items():
        assert _values(st["theorem1"], nodes) == [value] * len(nodes)  # exact (cleaned of 1e-15 noise)
        assert _values(st["theorem2"], nodes) == [value] * len(nodes)
        np.testing.assert_allclose(_values(st["simulated"], nodes), value, atol=1e-6)
    assert st["max_deviation"] == 15.0 and sorted(st["argmax"]) == [8, 10, 12, 15, 16]
    assert fig37.report["corollary3"] == {"max_deviation": 15.0, "argmax": [8, 10, 12, 15, 16], "argmin": [5, 9, 13]}
    assert fig37.report["theorem1"]["z_star"] == [pytest.approx(5.0)]  # z* = w / gamma2
    assert fig37.report["lemma2_residual"] < 1e-12
    assert not failed_checks(fig37)


def test_fig39_driver9_gives_7_10_13_16_19(fig39):
    st = fig39.steady_state
    path_values = {9: 7, 5: 10, 4: 13, 2: 16, 16: 19}  # x_1..x_5 of Fig. 3.8's numbering
    for node, value in path_values.items():
        assert st["theorem1"][str(node)] == value
        assert st["theorem2"][str(node)] == value
        assert st["simulated"][str(node)] == pytest.approx(value, abs=1e-6)
    branches = {7: [13], 13: [1, 6, 14], 16: [3, 7, 11], 19: [8, 10, 12, 15]}
    for value, nodes in branches.items():
        assert _values(st["theorem2"], nodes) == [value] * len(nodes)
        np.testing.assert_allclose(_values(st["simulated"], nodes), value, atol=1e-6)
    part = fig39.report["paths"][0]["partition"]
    # V_1 = {13}, V_2 = {} (only v_2 itself), V_3 = {1, 6, 14}, V_4 = {3, 7, 11}, V_5 = {8, 10, 12, 15}
    assert part == {"9": [9, 13], "5": [5], "4": [1, 4, 6, 14], "2": [2, 3, 7, 11], "16": [8, 10, 12, 15, 16]}
    assert st["max_deviation"] == 12.0  # Corollary 3: d_G(9, 16) |w| = 4 * 3


def test_cli_writes_the_documented_json_and_figures(tmp_path):
    parser = argparse.ArgumentParser(prog="mjbench")
    sub = parser.add_subparsers(dest="command", required=True)
    register_network_command(sub)
    out = tmp_path / "fig37"
    args = parser.parse_args(["network", str(SCENARIOS / "thesis_fig37_driver5.yaml"), "--out", str(out),
                              "--set", "output.samples=601"])
    assert args.handler(args) == 0
    st = json.loads((out / "steady_state.json").read_text())
    assert list(st) == ["nodes", "theorem1", "theorem2", "simulated", "max_deviation", "argmax"]
    assert st["nodes"] == list(range(1, 17))
    assert st["theorem1"]["16"] == 20.0 and st["theorem2"]["5"] == 5.0
    for name in ("report.json", "trajectories.npz", "trajectories.png", "graph.png"):
        assert (out / name).stat().st_size > 0
    assert (out / "trajectories.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    data = np.load(out / "trajectories.npz")
    assert data["x"].shape == (601, 16) and data["z"].shape == (601, 1)
