"""Run a network scenario: simulate, evaluate every closed form, compare, write the results.

Outputs (in the ``--out`` folder):

* ``steady_state.json``: ``{"nodes": [...], "theorem1": {node: value} | null, "theorem2": {node:
  value} | null, "simulated": {node: final value}, "max_deviation": float | null, "argmax": [...] | null}``.
  Theorem 1/2 are evaluated at the inputs' values at t = duration (for constant inputs: the steady
  state; for time-varying ones: Corollary 1's reference x_ref(T)); ``max_deviation`` / ``argmax``
  are max_i |x*_i - c| and its nodes (Corollary 3), null without a driver.
* ``report.json``: Lemma 1 (eigenvalues, Hurwitz), Lemma 2 residual, cross-checks of the closed
  forms against each other and against the simulation, Corollary 1's bound, Corollary 3, the
  effective-resistance form, the path partition (3.31), the periodic steady state, Sec. 3.3's
  average (without a driver), and the placement result if asked for.
* ``trajectories.npz``: ``t`` (N,), ``x`` (N, n), ``z`` (N, p), ``labels`` (n,).
* ``trajectories.png``, ``graph.png`` (unless ``output.figures: false``).
* ``placement.json`` when the scenario has a ``placement`` section.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mjbench.errors import MjbenchInputError
from mjbench.io.atomic import write_text_atomic
from mjbench.network import dynamics, placement, theory
from mjbench.network import schema as S
from mjbench.network.model import NetworkSystem, build_graph, initial_state, system_from_scenario


MAX_STORED_VALUES = 20_000_000
COROLLARY1_MAX_NODES = 300


@dataclass
class NetworkRun:
    """Everything a run computed; ``steady_state`` and ``report`` are JSON-ready dicts."""

    scenario: S.NetworkScenario
    system: NetworkSystem
    trajectory: dynamics.Trajectory
    steady_state: dict
    report: dict
    placement: dict | None = None
    groups: list[list[int]] = field(default_factory=list)
    group_values: list[float] | None = None


def _labels(system: NetworkSystem, indices) -> list[int]:
    return [system.graph.labels[int(i)] for i in indices]


def _by_node(system: NetworkSystem, values) -> dict[str, float]:
    return {str(label): _clean(v) for label, v in zip(system.graph.labels, values)}


def _clean(v: float) -> float:
    """Round-off noise below 1e-12 relative is removed so that integers print as integers."""
    v = float(v)
    r = round(v)
    return float(r) if abs(v - r) <= 1e-11 * max(1.0, abs(v)) else v


def constant_tail(system: NetworkSystem, t_end: float) -> tuple[bool, float]:
    """(inputs constant on [t0, t_end], t0): t0 = the last breakpoint before t_end (or 0)."""
    t0 = max([0.0, *dynamics.breakpoints(system, t_end)])
    for sig in system.signals:
        f = sig.segment_form(t0, t_end)
        if f.a1 != 0.0 or any(a != 0.0 or b != 0.0 for a, b in f.trig.values()):
            return False, t0
    return True, t0


def run_network(scenario: S.NetworkScenario) -> NetworkRun:
    """Simulate and analyse a validated scenario (MjbenchInputError for inconsistent input)."""
    graph = build_graph(scenario.graph)
    if graph.n * scenario.output.samples > MAX_STORED_VALUES:
        raise MjbenchInputError(
            f"output.samples: {scenario.output.samples} samples x {graph.n} agents exceeds {MAX_STORED_VALUES:.0e} stored "
            "values; lower output.samples"
        )
    system = system_from_scenario(scenario, graph)
    eta0 = initial_state(scenario, system)
    plan = _placement(scenario, system) if scenario.placement is not None else None
    T = scenario.duration_s
    traj = dynamics.simulate(system, eta0, T, scenario.output.samples, scenario.integrator.method,
                             scenario.integrator.rtol, scenario.integrator.atol)
    u_end = system.inputs(T)
    c_end, w_end = float(u_end[0]), u_end[1:]
    constant, t_const = constant_tail(system, T)
    labels = list(graph.labels)
    report: dict[str, Any] = {
        "scenario": scenario.name,
        "graph": {"nodes": graph.n, "edges": len(graph.edges), "is_tree": graph.is_tree,
                  "edge_list": [[graph.labels[i], graph.labels[j]] for i, j in graph.edges]},
        "drivers": _labels(system, system.drivers),
        "misbehaving": _labels(system, system.misbehaving),
        "gamma1": system.gamma1, "gamma2": system.gamma2,
        "inputs_at_end": {"c": c_end, "w": [float(v) for v in w_end]},
        "inputs_constant_at_end": constant,
        "inputs_constant_since_s": t_const if constant else None,
        "integrator": {"method": traj.method, "tolerance": traj.tolerance, "samples": len(traj.t), "duration_s": T},
    }
    final = traj.x[-1]
    steady: dict[str, Any] = {"nodes": labels, "theorem1": None, "theorem2": None,
                              "simulated": _by_node(system, final), "max_deviation": None, "argmax": None}
    if system.p == 0:
        report.update(_uncontrolled(system, traj, eta0))
        pattern = np.linalg.pinv(graph.laplacian, hermitian=True) @ (system.D.sum(axis=1) - system.q / system.n)
        groups = _groups(pattern)
        run = NetworkRun(scenario, system, traj, steady, report, plan, groups, None)
        return run
    stab = theory.lemma1(system)
    report["lemma1"] = {"hurwitz": stab.hurwitz, "max_real_part": stab.slowest,
                        "settling_time_1e-9_s": stab.settling_time(),
                        "eigenvalues": [[float(e.real), float(e.imag)] for e in stab.eigenvalues]}
    report["lemma2_residual"] = theory.lemma2_residual(system)
    x_star, z_star = theory.theorem1(system, c_end, w_end)
    eta_320 = theory.steady_state_eq320(system, u_end)
    grounded = theory.steady_state_grounded(graph, system.drivers, system.misbehaving, c_end, w_end)
    settled = constant and (T - t_const) * -stab.slowest > math.log(1e9)
    report["theorem1"] = {
        "x_star": _by_node(system, x_star), "z_star": [float(v) for v in z_star],
        "eq320_max_difference": float(np.max(np.abs(eta_320[: system.n] - x_star))),
        "grounded_laplacian_max_difference": float(np.max(np.abs(grounded - x_star))),
        "simulated_max_difference": float(np.max(np.abs(final - x_star))),
        "simulation_settled": bool(settled),
    }
    steady["theorem1"] = _by_node(system, x_star)
    top, arg, argmin = theory.deviation_extremes(x_star, c_end)
    steady["max_deviation"] = _clean(top)
    steady["argmax"] = _labels(system, arg)
    report["deviation"] = {"max": _clean(top), "argmax": _labels(system, arg), "argmin": _labels(system, argmin),
                           "simulated_final_max": float(np.max(np.abs(final - c_end)))}
    if system.p == 1:
        report.update(_single_driver(system, x_star, c_end, w_end))
        if "theorem2" in report and report["theorem2"] is not None:
            steady["theorem2"] = report["theorem2"]["x_star"]
    time_varying = (not constant) or bool(dynamics.breakpoints(system, T))
    if time_varying and system.n <= COROLLARY1_MAX_NODES:
        report["corollary1"] = _corollary1(system, traj, eta0)
    elif time_varying:
        report["corollary1"] = {"skipped": f"more than {COROLLARY1_MAX_NODES} agents (the L1 gain quadrature is O(n^3) per step)"}
    if not constant:
        periodic = theory.periodic_steady_state(system, traj.t, t_const)
        if periodic is not None:
            tail = traj.t >= T - 0.1 * T
            report["periodic_steady_state"] = {
                "amplitude": _by_node(system, 0.5 * (periodic[tail].max(axis=0) - periodic[tail].min(axis=0))),
                "simulated_amplitude": _by_node(system, 0.5 * (traj.x[tail].max(axis=0) - traj.x[tail].min(axis=0))),
                "max_difference_last_10pct": float(np.max(np.abs(periodic[tail] - traj.x[tail]))),
            }
    if plan is not None:
        report["placement"] = {"best": plan["best"], "method": plan["method"]}
    # groups: level sets of the steady-state pattern (x* - c for w = 1, independent of the inputs)
    if system.q == 1:
        pattern, _ = theory.theorem1(system, 0.0, 1.0)
    else:
        pattern = x_star - c_end if np.any(w_end != 0) else theory.theorem1(system, 0.0, np.ones(system.q))[0]
    groups = _groups(pattern)
    values = [float(np.mean(x_star[g])) for g in groups] if constant else None
    return NetworkRun(scenario, system, traj, steady, report, plan, groups, values)


def _groups(pattern: np.ndarray) -> list[list[int]]:
    from mjbench.network.figures import groups_by_value

    return groups_by_value(pattern, rel_tol=1e-6)


def _single_driver(system: NetworkSystem, x_star: np.ndarray, c: float, w: np.ndarray) -> dict:
    graph, d = system.graph, system.drivers[0]
    out: dict[str, Any] = {}
    paths = []
    for m in system.misbehaving:
        unique = graph.has_unique_path(d, m)
        entry: dict[str, Any] = {"misbehaving": graph.labels[m], "distance": int(graph.distance_matrix[d, m]),
                                 "effective_resistance": theory.effective_resistance(graph, d, m),
                                 "path_unique": unique,
                                 "argmax_of_potential": _labels(system, theory.potential_argmax(graph, d, m)) if d != m else None}
        if unique:
            part = theory.path_partition(graph, d, m)
            entry["path"] = _labels(system, part.path)
            entry["partition"] = {str(graph.labels[v]): _labels(system, part.members(k)) for k, v in enumerate(part.path)}
        paths.append(entry)
    out["paths"] = paths
    if system.q == 1:
        m = system.misbehaving[0]
        out["effective_resistance_form"] = {
            "max_deviation": abs(float(w[0])) * paths[0]["effective_resistance"],
            "note": "max_i |x*_i - c| = |w| R_eff(v_d, v_m) on any connected graph",
        }
        if paths[0]["path_unique"]:
            c3 = theory.corollary3(graph, d, m, float(w[0]))
            out["corollary3"] = {"max_deviation": _clean(c3.max_deviation), "argmax": _labels(system, c3.argmax),
                                 "argmin": _labels(system, c3.argmin)}
    if all(p["path_unique"] for p in paths):
        formula = theory.theorem2(graph, d, list(system.misbehaving), c, w, require_tree=False)
        entry = {"x_star": _by_node(system, formula), "max_difference_to_theorem1": float(np.max(np.abs(formula - x_star))),
                 "graph_is_tree": graph.is_tree}
        if graph.is_tree:
            out["theorem2"] = entry
        else:
            out["theorem2"] = None
            out["path_formula_on_cyclic_graph"] = entry
    else:
        out["theorem2"] = None
    return out


def _corollary1(system: NetworkSystem, traj: dynamics.Trajectory, eta0: np.ndarray) -> dict:
    c1 = theory.corollary1(system, traj, eta0)
    tail = traj.t >= traj.t[-1] * 0.9
    return {
        "ultimate_bound": _by_node(system, c1.ultimate),
        "derivative_bound": [float(v) for v in c1.derivative_bound],
        "observed_max_last_10pct": _by_node(system, np.abs(c1.e_tilde[tail]).max(axis=0)),
        "bound_margin_min": float(np.min(c1.bound - np.abs(c1.e_tilde))),
        "bound_holds": bool(np.all(np.abs(c1.e_tilde) <= c1.bound + 1e-9)),
    }


def _uncontrolled(system: NetworkSystem, traj: dynamics.Trajectory, eta0: np.ndarray) -> dict:
    n = system.n
    w_int = sum(sig.integral(traj.t) for sig in system.disturbances)
    predicted = theory.uncontrolled_average(eta0[:n], traj.t, w_int)
    mean = traj.x.mean(axis=1)
    spread = traj.x.max(axis=1) - traj.x.min(axis=1)
    return {"uncontrolled": {
        "average_final": float(mean[-1]), "average_predicted_eq36": float(predicted[-1]),
        "average_max_difference": float(np.max(np.abs(mean - predicted))),
        "max_abs_state_final": float(np.max(np.abs(traj.x[-1]))),
        "spread_final": float(spread[-1]), "spread_max_last_half": float(spread[len(spread) // 2:].max()),
        "note": "without a driver the average follows mean(x0) + int_0^t w / n (3.6): unbounded when int w diverges",
    }}


def _placement(scenario: S.NetworkScenario, system: NetworkSystem) -> dict:
    spec = scenario.placement
    graph = system.graph
    idx = lambda v, key: _checked(graph, v, key)  # noqa: E731
    if spec.misbehaving == "scenario":
        bad = list(system.misbehaving)
    elif spec.misbehaving == "all":
        bad = list(range(graph.n))
    else:
        bad = [idx(v, "placement.misbehaving") for v in spec.misbehaving]
    cand = list(range(graph.n)) if spec.candidates == "all" else [idx(v, "placement.candidates") for v in spec.candidates]
    if spec.exclude_misbehaving:
        cand = [c for c in cand if c not in set(bad)]
    if not cand:
        raise MjbenchInputError("placement: no candidate node is left for a driver (exclude_misbehaving removed them all)")
    if spec.drivers > len(cand):
        raise MjbenchInputError(f"placement.drivers: {spec.drivers} drivers but only {len(cand)} candidate nodes")
    obj = placement.Objective(graph, bad, spec.mode, spec.disturbance, system.gamma1, system.gamma2)
    keep = spec.top if spec.drivers > 1 else None
    result = placement.place(obj, cand, spec.drivers, spec.method, spec.max_subsets, keep=keep)

    def score(s: placement.Score) -> dict:
        return {"drivers": _labels(system, s.drivers), "max_deviation": _clean(s.value),
                "argmax": _labels(system, s.argmax), "worst_misbehaving": _labels(system, s.worst_misbehaving)}

    out = {
        "drivers": spec.drivers, "mode": spec.mode, "disturbance": spec.disturbance,
        "misbehaving": _labels(system, bad), "candidates": _labels(system, cand),
        "method": result.method, "subsets_total": result.subsets_total, "evaluations": result.evaluations,
        "best": score(result.best), "ranking": [score(s) for s in result.ranking],
        "exact_value": result.exact_value, "greedy_value": result.greedy_value,
        "local_search_value": result.local_search_value,
        "greedy_gap_to_local_search": (result.greedy_value - result.local_search_value) if result.method == "greedy" else None,
        "notes": result.notes,
    }
    return out


def _checked(graph, label, key) -> int:
    try:
        return graph.index(label)
    except MjbenchInputError as error:
        raise MjbenchInputError(f"{key}: {error}") from None


def write_network_run(run: NetworkRun, out: Path) -> list[Path]:
    """Write every output of :func:`run_network` into ``out`` (created); returns the paths written."""
    out = Path(out)
    written = [write_text_atomic(out / "steady_state.json", json.dumps(run.steady_state, indent=2) + "\n"),
               write_text_atomic(out / "report.json", json.dumps(run.report, indent=2) + "\n")]
    if run.placement is not None:
        written.append(write_text_atomic(out / "placement.json", json.dumps(run.placement, indent=2) + "\n"))
    npz = out / "trajectories.npz"
    tmp = out / ".trajectories.tmp.npz"
    np.savez_compressed(tmp, t=run.trajectory.t, x=run.trajectory.x, z=run.trajectory.z,
                        labels=np.array(run.system.graph.labels))
    tmp.replace(npz)
    written.append(npz)
    if run.scenario.output.figures:
        written.extend(write_figures(run, out))
    return written


def write_figures(run: NetworkRun, out: Path) -> list[Path]:
    from mjbench.network import figures

    system, traj = run.system, run.trajectory
    node_group = np.zeros(system.n, dtype=int)
    for k, members in enumerate(run.groups):
        node_group[members] = k
    average = None
    title = f"{run.scenario.name}: " + (run.scenario.description or "")
    if system.p == 0:
        w_int = sum(sig.integral(traj.t) for sig in system.disturbances)
        average = theory.uncontrolled_average(traj.x[0], traj.t, w_int)
    paths = []
    paths.append(figures.plot_trajectories(out / "trajectories.png", traj.t, traj.x, system.graph, run.groups,
                                           run.group_values, system.drivers, system.misbehaving, title, average))
    highlight = None
    if system.p == 1 and system.q == 1:
        highlight = system.graph.shortest_path(system.drivers[0], system.misbehaving[0])
    paths.append(figures.plot_graph(out / "graph.png", system.graph, node_group, len(run.groups), system.drivers,
                                    system.misbehaving, highlight, title))
    return paths
