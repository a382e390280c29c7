"""Numerical studies beyond the thesis (their numbers are quoted in docs/network.md).

* :func:`cycle_conjecture_study`: the thesis (Sec. 3.7) conjectures that Theorem 2 extends to
  graphs with cycles "without violating the uniqueness of the path P_dm". On random connected
  graphs with cycles, compare Theorem 1 with the path formula x*_i = c + d_G(v_d, v_k) w (V_k =
  components left when the edges of P_dm are deleted) where P_dm is unique, and check at v_m,
  where it is not, whether x*_m = c + d_G(v_d, v_m) w (what any partition formula would give).
* :func:`greedy_gap_study`: greedy (+ 1-swap) k-driver placement against the exact optimum.
* :func:`nearest_driver_study`: on graphs with cycles, is the best single driver (d != m) always a
  neighbour of v_m ("as close as possible" in hops), or does effective resistance decide?

Run ``python -m mjbench.network.studies`` to reproduce the documented numbers (about a minute).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from mjbench.network import graphs as G
from mjbench.network import placement, theory
from mjbench.network.model import NetworkSystem


def _tree_with_offpath_cycles(n: int, rng: np.random.Generator):
    """A random tree with (d, m) and extra edges only inside the parts V_k: P_dm stays unique."""
    tree = G.random_tree(n, rng)
    d, m = (int(v) for v in rng.choice(n, size=2, replace=False))
    path = tree.shortest_path(d, m)
    comp = tree.components_without_edges(list(zip(path, path[1:])))
    present = set(tree.edges)
    options = [(a, b) for a in range(n) for b in range(a + 1, n) if comp[a] == comp[b] and (a, b) not in present]
    if not options:
        return None
    k = int(rng.integers(1, len(options) + 1)) if len(options) > 1 else 1
    chosen = [options[int(i)] for i in rng.choice(len(options), size=min(k, len(options)), replace=False)]
    labels = tree.labels
    edges = [(labels[a], labels[b]) for a, b in list(present) + chosen]
    return G.Graph.from_edges(edges, nodes=labels), d, m


def cycle_conjecture_study(count: int = 2000, seed: int = 1, n_min: int = 4, n_max: int = 20) -> dict:
    """Counts of graphs tried, unique / non-unique d-m paths, and counterexamples (see module doc)."""
    rng = np.random.default_rng(seed)
    stats = {"graphs_with_cycles": 0, "unique_path": 0, "unique_path_counterexamples": 0,
             "unique_path_max_error": 0.0, "nonunique_path": 0, "nonunique_formula_fails_at_vm": 0,
             "nonunique_min_gap_distance_minus_resistance": None, "nonunique_resistance_form_max_error": 0.0,
             "path_uniqueness_tests_agree": 0, "nodes_still_on_lattice_fraction_nonunique": None}
    lattice_nodes = lattice_total = 0
    min_gap = np.inf
    while stats["graphs_with_cycles"] < count:
        n = int(rng.integers(n_min, n_max + 1))
        if stats["graphs_with_cycles"] % 2 == 0:
            extra = int(rng.integers(1, n + 1))
            graph = G.random_connected(n, extra, rng)
            d, m = (int(v) for v in rng.choice(n, size=2, replace=False))
        else:
            built = _tree_with_offpath_cycles(n, rng)
            if built is None:
                continue
            graph, d, m = built
        if graph.is_tree:
            continue
        stats["graphs_with_cycles"] += 1
        g1, g2 = rng.uniform(0.2, 5.0, size=2)
        c, w = rng.uniform(-10, 10, size=2)
        system = NetworkSystem.build(graph, [d], [m], g1, g2, c, w, by_label=False)
        x_star, _ = theory.theorem1(system, c, w)
        scale = 1.0 + abs(c) + abs(w) * n
        unique = graph.has_unique_path(d, m)
        # independent checks of the bridge test: delete each edge of P_dm and see d, m separate;
        # and, on small graphs, enumerate the simple paths
        path = graph.shortest_path(d, m)
        by_deletion = all(graph.components_without_edges([e])[d] != graph.components_without_edges([e])[m]
                          for e in zip(path, path[1:]))
        agree = unique == by_deletion
        if n <= 10:
            agree = agree and unique == (graph.count_simple_paths(d, m, limit=2) == 1)
        stats["path_uniqueness_tests_agree"] += int(agree)
        if unique:
            stats["unique_path"] += 1
            formula = theory.theorem2(graph, d, m, c, w, require_tree=False)
            err = float(np.max(np.abs(formula - x_star)))
            stats["unique_path_max_error"] = max(stats["unique_path_max_error"], err)
            if err > 1e-8 * scale:
                stats["unique_path_counterexamples"] += 1
        else:
            stats["nonunique_path"] += 1
            dist = int(graph.distance_matrix[d, m])
            if abs(x_star[m] - (c + dist * w)) > 1e-8 * scale:
                stats["nonunique_formula_fails_at_vm"] += 1
            r_eff = theory.effective_resistance(graph, d, m)
            min_gap = min(min_gap, dist - r_eff)
            stats["nonunique_resistance_form_max_error"] = max(
                stats["nonunique_resistance_form_max_error"], float(abs(x_star[m] - c - w * r_eff)))
            k = (x_star - c) / w
            lattice_nodes += int(np.sum(np.abs(k - np.round(k)) < 1e-8))
            lattice_total += n
    stats["nonunique_min_gap_distance_minus_resistance"] = float(min_gap) if np.isfinite(min_gap) else None
    stats["nodes_still_on_lattice_fraction_nonunique"] = lattice_nodes / lattice_total if lattice_total else None
    stats["seed"], stats["n_range"] = seed, [n_min, n_max]
    return stats


def greedy_gap_study(count: int = 300, seed: int = 2, n_min: int = 10, n_max: int = 18, ks=(2, 3, 4),
                     trees: bool = False, mode: str = "any_one") -> dict:
    """Greedy and greedy + 1-swap against the exact k-driver optimum (worst case over all agents)."""
    rng = np.random.default_rng(seed)
    ratios_greedy, ratios_swap = [], []
    zero_optimum = greedy_missed_zero = swap_missed_zero = 0
    for _ in range(count):
        n = int(rng.integers(n_min, n_max + 1))
        graph = G.random_tree(n, rng) if trees else G.random_connected(n, int(rng.integers(0, n + 1)), rng)
        k = int(rng.choice(ks))
        if mode == "any_one":
            obj = placement.Objective(graph, range(n), "any_one", 1.0)
        else:
            bad = [int(v) for v in rng.choice(n, size=int(rng.integers(2, 5)), replace=False)]
            obj = placement.Objective(graph, bad, "simultaneous", 1.0)
        greedy, swap, exact = placement.greedy_vs_exact(obj, range(n), k)
        if exact <= 1e-12:  # e.g. a driver on every misbehaving agent: ratios are undefined
            zero_optimum += 1
            greedy_missed_zero += int(greedy > 1e-12)
            swap_missed_zero += int(swap > 1e-12)
            continue
        ratios_greedy.append(greedy / exact)
        ratios_swap.append(swap / exact)
    rg, rs = np.array(ratios_greedy), np.array(ratios_swap)
    tol = 1e-9
    return {"instances": count, "trees": trees, "mode": mode, "n_range": [n_min, n_max], "k": list(ks), "seed": seed,
            "zero_optimum_instances": zero_optimum, "greedy_missed_zero_optimum": greedy_missed_zero,
            "swap_missed_zero_optimum": swap_missed_zero, "ratio_instances": len(ratios_greedy),
            "greedy_optimal_fraction": float(np.mean(rg <= 1 + tol)), "greedy_worst_ratio": float(rg.max()),
            "greedy_mean_ratio": float(rg.mean()),
            "swap_optimal_fraction": float(np.mean(rs <= 1 + tol)), "swap_worst_ratio": float(rs.max())}


def nearest_driver_study(count: int = 2000, seed: int = 3, n_min: int = 5, n_max: int = 20) -> dict:
    """How often the best driver d != m is not a neighbour of v_m (graphs with cycles)."""
    rng = np.random.default_rng(seed)
    not_neighbour = tried = 0
    hop_rank_worse = 0
    example = None
    while tried < count:
        n = int(rng.integers(n_min, n_max + 1))
        graph = G.random_connected(n, int(rng.integers(1, 2 * n + 1)), rng)
        if graph.is_tree:
            continue
        tried += 1
        m = int(rng.integers(0, n))
        obj = placement.Objective(graph, [m], "any_one", 1.0)
        scores = sorted((obj.score([d]) for d in range(n) if d != m), key=lambda s: (round(s.value, 12), s.drivers))
        best = scores[0]
        hops = graph.distance_matrix[m]
        if hops[best.drivers[0]] > 1:
            not_neighbour += 1
            if example is None:
                example = {"edges": [[graph.labels[i], graph.labels[j]] for i, j in graph.edges],
                           "misbehaving": graph.labels[m], "best_driver": graph.labels[best.drivers[0]],
                           "best_value": best.value, "best_hops": int(hops[best.drivers[0]]),
                           "best_neighbour_value": min(s.value for s in scores if hops[s.drivers[0]] == 1)}
        # does ranking by hops ever put a strictly worse driver first?
        nearest = [s for s in scores if hops[s.drivers[0]] == 1]
        if min(s.value for s in nearest) > best.value + 1e-12:
            hop_rank_worse += 1
    return {"graphs": tried, "seed": seed, "n_range": [n_min, n_max],
            "best_driver_not_a_neighbour": not_neighbour, "every_neighbour_strictly_worse": hop_rank_worse,
            "example": example}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--conjecture", type=int, default=4000)
    parser.add_argument("--greedy", type=int, default=300)
    parser.add_argument("--nearest", type=int, default=2000)
    args = parser.parse_args(argv)
    out = {}
    t0 = time.time()
    out["cycle_conjecture"] = cycle_conjecture_study(args.conjecture)
    out["greedy_gap_graphs"] = greedy_gap_study(args.greedy)
    out["greedy_gap_trees"] = greedy_gap_study(args.greedy, trees=True)
    out["greedy_gap_simultaneous"] = greedy_gap_study(args.greedy, mode="simultaneous")
    out["nearest_driver"] = nearest_driver_study(args.nearest)
    out["wall_time_s"] = round(time.time() - t0, 1)
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
