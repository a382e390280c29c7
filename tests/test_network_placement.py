"""Driver placement, several drivers, and the numerical studies (beyond the thesis)."""

import itertools
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mjbench.errors import MjbenchInputError
from mjbench.network import graphs as G
from mjbench.network import placement, studies, theory
from mjbench.network.loader import load_network_scenario
from mjbench.network.model import NetworkSystem
from mjbench.network.run import run_network

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios" / "network"
FIG31 = [(9, 5), (5, 4), (4, 2), (2, 16), (9, 13), (4, 1), (4, 6), (6, 14), (2, 3), (2, 7), (7, 11),
         (16, 8), (16, 10), (8, 12), (10, 15)]


def test_single_driver_ranking_on_the_fig31_tree_is_by_distance():
    """Corollary 3 as a placement rule: max deviation = d_G(v_d, v_m) |w|."""
    graph = G.Graph.from_edges(FIG31)
    m = graph.index(16)
    obj = placement.Objective(graph, [m], "any_one", 5.0)
    result = placement.place(obj, range(graph.n), 1)
    assert result.method == "exact" and len(result.ranking) == 16
    for score in result.ranking:
        assert score.value == pytest.approx(5.0 * graph.distance_matrix[score.drivers[0], m])
    assert result.best.drivers == (m,) and result.best.value == 0.0
    values = [s.value for s in result.ranking]
    assert all(b >= a - 1e-9 for a, b in zip(values, values[1:]))


def test_placement_scenario_excluding_the_misbehaving_agent():
    run = run_network(load_network_scenario(SCENARIOS / "fig31_placement_misbehaving16.yaml", ["output.samples=2"]))
    plan = run.placement
    assert [r["drivers"][0] for r in plan["ranking"][:3]] == [2, 8, 10]
    assert [r["max_deviation"] for r in plan["ranking"][:4]] == [5.0, 5.0, 5.0, 10.0]
    assert 16 not in plan["candidates"] and len(plan["ranking"]) == 15
    assert plan["ranking"][-1] == {"drivers": [13], "max_deviation": 25.0, "argmax": [8, 10, 12, 15, 16],
                                   "worst_misbehaving": [16]}  # node 13, 5 hops away
    assert plan["best"]["argmax"] == [8, 10, 12, 15, 16]  # V_m


def test_worst_case_single_driver_on_a_tree_is_its_centre():
    run = run_network(load_network_scenario(SCENARIOS / "fig31_placement_worst_case.yaml", ["output.samples=2"]))
    graph = run.system.graph
    ecc = graph.distance_matrix.max(axis=1)
    centre = sorted(graph.labels[i] for i in np.flatnonzero(ecc == ecc.min()))
    best = [r["drivers"][0] for r in run.placement["ranking"] if r["max_deviation"] == ecc.min()]
    assert sorted(best) == centre == [2, 4]


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10_000), k=st.integers(2, 3), mode=st.sampled_from(["any_one", "simultaneous"]))
def test_multi_driver_objective_equals_theorem1_extension(seed, k, mode):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(k + 2, 11))
    graph = G.random_connected(n, int(rng.integers(0, n)), rng)
    bad = [int(v) for v in rng.choice(n, size=int(rng.integers(1, 4)), replace=False)]
    drivers = [int(v) for v in rng.choice(n, size=k, replace=False)]
    obj = placement.Objective(graph, bad, mode, 2.5)
    score = obj.score(drivers)
    if mode == "simultaneous":
        system = NetworkSystem.build(graph, drivers, bad, 1.3, 0.7, 0.0, 2.5, by_label=False)
        expected = np.abs(theory.theorem1(system, 0.0, 2.5)[0]).max()
    else:
        expected = max(np.abs(theory.theorem1(NetworkSystem.build(graph, drivers, [m], 1.3, 0.7, 0.0, 2.5,
                                                                  by_label=False), 0.0, 2.5)[0]).max() for m in bad)
    assert score.value == pytest.approx(expected, abs=1e-9)


def test_exact_beats_or_ties_greedy_and_enumerates_every_subset():
    rng = np.random.default_rng(8)
    graph = G.random_connected(11, 6, rng)
    obj = placement.Objective(graph, range(graph.n), "any_one", 1.0)
    exact = placement.place(obj, range(graph.n), 3, method="exact")
    assert exact.subsets_total == len(exact.ranking) == 165
    brute = min(obj.score(s).value for s in itertools.combinations(range(graph.n), 3))
    assert exact.best.value == pytest.approx(brute)
    greedy = placement.place(obj, range(graph.n), 3, method="greedy")
    assert greedy.local_search_value <= greedy.greedy_value + 1e-12
    assert exact.best.value <= greedy.local_search_value + 1e-12


def test_auto_switches_to_greedy_and_reports_the_gap(tmp_path):
    overrides = ["output.samples=2", "placement.max_subsets=100"]
    run = run_network(load_network_scenario(SCENARIOS / "grid_two_drivers_two_misbehaving.yaml", overrides))
    plan = run.placement
    assert plan["method"] == "greedy" and plan["subsets_total"] == 2300
    assert plan["greedy_gap_to_local_search"] >= 0.0
    assert plan["best"]["max_deviation"] == pytest.approx(plan["local_search_value"])


def test_grid_scenario_two_drivers_two_misbehaving_agents():
    run = run_network(load_network_scenario(SCENARIOS / "grid_two_drivers_two_misbehaving.yaml"))
    st_ = run.steady_state
    assert st_["theorem1"]["1"] == 1.0 and st_["theorem1"]["25"] == 1.0  # drivers at c
    assert st_["theorem2"] is None  # not a tree, several drivers
    assert run.report["lemma1"]["hurwitz"]
    assert run.report["theorem1"]["simulated_max_difference"] < 1e-9
    assert run.report["theorem1"]["grounded_laplacian_max_difference"] < 1e-12
    assert sum(run.report["theorem1"]["z_star"]) == pytest.approx(1.0)  # gamma2 sum z* = sum w = 2 - 1
    assert run.placement["method"] == "exact" and run.placement["subsets_total"] == 2300


def test_placement_errors_are_input_errors():
    base = SCENARIOS / "fig31_placement_misbehaving16.yaml"
    with pytest.raises(MjbenchInputError, match="placement.candidates: node 99 is not in the graph"):
        run_network(load_network_scenario(base, ["placement.candidates=[1, 99]"]))
    with pytest.raises(MjbenchInputError, match="no candidate node is left"):
        run_network(load_network_scenario(base, ["placement.candidates=[16]"]))
    with pytest.raises(MjbenchInputError, match="3 drivers but only 2 candidate"):
        run_network(load_network_scenario(base, ["placement.candidates=[1, 2]", "placement.drivers=3"]))


def test_cycle_conjecture_study_small():
    """The documented study, scaled down: no counterexample where P_dm is unique; always off where not."""
    stats = studies.cycle_conjecture_study(count=150, seed=11)
    assert stats["graphs_with_cycles"] == 150
    assert stats["unique_path"] > 30 and stats["nonunique_path"] > 30
    assert stats["unique_path_counterexamples"] == 0
    assert stats["nonunique_formula_fails_at_vm"] == stats["nonunique_path"]
    assert stats["nonunique_min_gap_distance_minus_resistance"] > 0
    assert stats["nonunique_resistance_form_max_error"] < 1e-9
    assert stats["path_uniqueness_tests_agree"] == 150


def test_greedy_study_small_and_nearest_driver_counterexample():
    gap = studies.greedy_gap_study(count=8, seed=5, n_min=8, n_max=10, ks=(2, 3))
    assert gap["swap_worst_ratio"] <= gap["greedy_worst_ratio"] + 1e-12 and gap["greedy_worst_ratio"] >= 1.0
    # K_{2,4}-like: m joined to 4 nodes that all join c; c (2 hops) beats each neighbour (1 hop)
    edges = [(1, b) for b in (2, 3, 4, 5)] + [(b, 6) for b in (2, 3, 4, 5)]
    graph = G.Graph.from_edges(edges)
    obj = placement.Objective(graph, [graph.index(1)], "any_one", 1.0)
    by_driver = {graph.labels[d]: obj.score([d]).value for d in range(1, graph.n)}
    assert by_driver[6] == pytest.approx(0.5) and by_driver[2] == pytest.approx(0.625)
    assert min(by_driver, key=by_driver.get) == 6


@pytest.mark.parametrize("mode", ["any_one", "simultaneous"])
def test_large_graph_fast_path_equals_theorem1(mode):
    rng = np.random.default_rng(12)
    graph = G.random_connected(30, 25, rng)
    bad = [3, 17, 22]
    slow = placement.Objective(graph, bad, mode, -1.7)
    fast = placement.Objective(graph, bad, mode, -1.7)
    fast.fast_threshold = 0
    for d in range(graph.n):
        a, b = slow.score([d]), fast.score([d])
        assert a.value == pytest.approx(b.value, abs=1e-9)
        assert a.argmax == b.argmax and a.worst_misbehaving == b.worst_misbehaving
