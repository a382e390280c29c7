"""Closed forms of Chapter 3 against simulation, on random trees and random connected graphs (hypothesis).

The simulation is the exact matrix exponential of the closed loop from random initial states, run
until the slowest mode of A_g has decayed by 1e-13; the closed forms are computed independently
(J^-1, path partitions, grounded Laplacians). Any wrong sign, index or formula makes these fail.
"""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mjbench.network import dynamics, theory
from mjbench.network import graphs as G
from mjbench.network import schema as S
from mjbench.network.model import NetworkSystem
from mjbench.network.signals import Signal

SETTINGS = dict(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
gains = st.floats(0.2, 5.0)
values = st.floats(-10.0, 10.0)


@st.composite
def random_trees(draw, n_min=2, n_max=14):
    n = draw(st.integers(n_min, n_max))
    seq = draw(st.lists(st.integers(1, n), min_size=max(n - 2, 0), max_size=max(n - 2, 0)))
    if n <= 2:
        return G.path_graph(n)
    return G.Graph.from_edges(G.prufer_edges(seq, n), nodes=range(1, n + 1))


@st.composite
def random_connected_graphs(draw, n_min=3, n_max=12):
    tree = draw(random_trees(n_min, n_max))
    n = tree.n
    pairs = [(a, b) for a in range(1, n + 1) for b in range(a + 1, n + 1)]
    extra = draw(st.lists(st.sampled_from(pairs), max_size=2 * n, unique=True)) if pairs else []
    present = {(tree.labels[i], tree.labels[j]) for i, j in tree.edges}
    return G.Graph.from_edges(sorted(present | set(extra)), nodes=range(1, n + 1))


def _settled_final(system, seed, c, w):
    eta0 = np.random.default_rng(seed).uniform(-1, 1, system.n + system.p)
    stab = theory.lemma1(system)
    assert stab.hurwitz
    t_end = stab.settling_time(1e-13)
    return dynamics.simulate(system, eta0, t_end, samples=2).x[-1]


def _scale(c, w, n):
    return 1.0 + abs(c) + n * float(np.max(np.abs(np.atleast_1d(w))))


@settings(**SETTINGS)
@given(data=st.data(), graph=random_trees(), g1=gains, g2=gains, c=values, w=values)
def test_trees_theorem1_equals_simulation_and_theorem2(data, graph, g1, g2, c, w):
    d = data.draw(st.integers(0, graph.n - 1))
    m = data.draw(st.integers(0, graph.n - 1))
    system = NetworkSystem.build(graph, [d], [m], g1, g2, c, w, by_label=False)
    x1, z1 = theory.theorem1(system, c, w)
    x2 = theory.theorem2(graph, d, m, c, w)
    scale = _scale(c, w, graph.n)
    np.testing.assert_allclose(x2, x1, atol=1e-9 * scale)  # Theorem 2 == Theorem 1
    np.testing.assert_allclose(_settled_final(system, 0, c, w), x1, atol=1e-6 * scale)  # Theorem 1 == simulated
    assert z1[0] == pytest.approx(w / g2)
    # Corollary 3 and its location
    c3 = theory.corollary3(graph, d, m, w)
    top, argmax, argmin = theory.deviation_extremes(x1, c)
    assert top == pytest.approx(graph.distance_matrix[d, m] * abs(w), abs=1e-9 * scale)
    if d != m and abs(w) > 1e-6:
        assert sorted(argmax) == c3.argmax and sorted(argmin) == c3.argmin


@settings(**SETTINGS)
@given(data=st.data(), graph=random_connected_graphs(), g1=gains, g2=gains, c=values, w=values)
def test_connected_graphs_theorem1_equals_simulation(data, graph, g1, g2, c, w):
    d = data.draw(st.integers(0, graph.n - 1))
    m = data.draw(st.integers(0, graph.n - 1))
    system = NetworkSystem.build(graph, [d], [m], g1, g2, c, w, by_label=False)
    x1, z1 = theory.theorem1(system, c, w)
    scale = _scale(c, w, graph.n)
    np.testing.assert_allclose(_settled_final(system, 1, c, w), x1, atol=1e-6 * scale)
    eta = theory.steady_state_eq320(system, [c, w])  # (3.20)
    np.testing.assert_allclose(eta[:-1], x1, atol=1e-8 * scale)
    assert eta[-1] == pytest.approx(w / g2, abs=1e-8 * scale)
    assert theory.lemma2_residual(system) < 1e-9
    # beyond the thesis: gamma-free potential form, |w| R_eff, and where the maximum sits
    np.testing.assert_allclose(theory.steady_state_grounded(graph, [d], [m], c, w), x1, atol=1e-8 * scale)
    r_eff = theory.effective_resistance(graph, d, m)
    assert r_eff <= graph.distance_matrix[d, m] + 1e-12
    top, argmax, _ = theory.deviation_extremes(x1, c)
    assert top == pytest.approx(abs(w) * r_eff, abs=1e-8 * scale)
    if d != m and abs(w) > 1e-3:
        assert argmax == theory.potential_argmax(graph, d, m)


@settings(**SETTINGS)
@given(data=st.data(), graph=random_connected_graphs(n_min=1), g1=gains, g2=gains, c=values, w=values)
def test_driver_on_the_misbehaving_agent_gives_the_command(data, graph, g1, g2, c, w):
    """(3.17): b = d gives x* = 1 c."""
    d = data.draw(st.integers(0, graph.n - 1))
    system = NetworkSystem.build(graph, [d], [d], g1, g2, c, w, by_label=False)
    x1, _ = theory.theorem1(system, c, w)
    np.testing.assert_allclose(x1, c, atol=1e-9 * _scale(c, w, graph.n))
    np.testing.assert_allclose(_settled_final(system, 2, c, w), c, atol=1e-6 * _scale(c, w, graph.n))


@settings(**SETTINGS)
@given(data=st.data(), graph=random_connected_graphs(n_min=3, n_max=10), g1=gains, g2=gains, c=values)
def test_several_drivers_and_misbehaving_agents(data, graph, g1, g2, c):
    """Future work of Sec. 3.7: J = L + gamma1 sum b b^T; formula == grounded form == simulation."""
    n = graph.n
    p = data.draw(st.integers(1, min(3, n)))
    q = data.draw(st.integers(1, min(3, n)))
    drivers = data.draw(st.lists(st.integers(0, n - 1), min_size=p, max_size=p, unique=True))
    bad = data.draw(st.lists(st.integers(0, n - 1), min_size=q, max_size=q, unique=True))
    w = np.array(data.draw(st.lists(values, min_size=q, max_size=q)))
    system = NetworkSystem.build(graph, drivers, bad, g1, g2, c, list(w), by_label=False)
    x1, z1 = theory.theorem1(system, c, w)
    scale = _scale(c, w, n)
    np.testing.assert_allclose(theory.steady_state_grounded(graph, drivers, bad, c, w), x1, atol=1e-8 * scale)
    np.testing.assert_allclose(x1[drivers], c, atol=1e-8 * scale)
    assert g2 * z1.sum() == pytest.approx(w.sum(), abs=1e-8 * scale)  # the drivers absorb the total disturbance
    np.testing.assert_allclose(_settled_final(system, 3, c, w), x1, atol=1e-6 * scale)
    eta = theory.steady_state_eq320(system, [c, *w])
    np.testing.assert_allclose(eta[:n], x1, atol=1e-8 * scale)
    np.testing.assert_allclose(eta[n:], z1, atol=1e-8 * scale)


@settings(**SETTINGS)
@given(data=st.data(), tree=random_trees(n_min=4, n_max=14), c=values, w=values)
def test_tree_formula_on_graphs_with_cycles_iff_the_path_is_unique(data, tree, c, w):
    """The thesis' Sec. 3.7 conjecture, both directions (see docs/network.md for the proof)."""
    n = tree.n
    d, m = data.draw(st.lists(st.integers(0, n - 1), min_size=2, max_size=2, unique=True))
    path = tree.shortest_path(d, m)
    comp = tree.components_without_edges(list(zip(path, path[1:])))
    inside = [(a, b) for a in range(n) for b in range(a + 1, n) if comp[a] == comp[b] and (a, b) not in tree.edges]
    across = [(a, b) for a in range(n) for b in range(a + 1, n) if comp[a] != comp[b] and (a, b) not in tree.edges]
    extra = data.draw(st.lists(st.sampled_from(inside), max_size=4, unique=True)) if inside else []
    breaker = data.draw(st.sampled_from(across)) if across and data.draw(st.booleans()) else None
    edges = list(tree.edges) + extra + ([breaker] if breaker else [])
    graph = G.Graph.from_edges([(tree.labels[a], tree.labels[b]) for a, b in edges], nodes=tree.labels)
    system = NetworkSystem.build(graph, [d], [m], 1.0, 1.0, c, w, by_label=False)
    x1, _ = theory.theorem1(system, c, w)
    scale = _scale(c, w, n)
    if breaker is None:
        assert graph.has_unique_path(d, m)
        np.testing.assert_allclose(theory.theorem2(graph, d, m, c, w, require_tree=False), x1, atol=1e-9 * scale)
    else:  # an edge joining two parts puts a cycle through P_dm: x*_m = c + R_eff w, R_eff < d_G
        assert not graph.has_unique_path(d, m)
        assert graph.count_simple_paths(d, m) >= 2
        r_eff = theory.effective_resistance(graph, d, m)
        assert r_eff < graph.distance_matrix[d, m] - 1e-9
        assert x1[m] == pytest.approx(c + r_eff * w, abs=1e-9 * scale)
        with pytest.raises(ValueError):
            theory.path_partition(graph, d, m)


def test_lemma1_hurwitz_for_every_driver_and_unstable_without():
    graph = G.grid_graph(3, 4)
    for d in range(graph.n):
        system = NetworkSystem.build(graph, [d], [5], 1.0, 1.0, 0.0, 1.0, by_label=False)
        assert theory.lemma1(system).hurwitz
    uncontrolled = NetworkSystem.build(graph, [], [5], 1.0, 1.0, 0.0, 1.0, by_label=False)
    stab = theory.lemma1(uncontrolled)
    assert not stab.hurwitz and stab.slowest == pytest.approx(0.0, abs=1e-12)  # the zero eigenvalue of -L


def test_literal_equations_match_the_compact_form():
    """(3.1), (3.2), (3.7)-(3.9) term by term == A_g eta + B_g u* (3.12)."""
    rng = np.random.default_rng(4)
    graph = G.random_connected(9, 5, rng)
    w = Signal([S.ConstantTerm(type="constant", value=1.0), S.SineTerm(type="sine", amplitude=2.0, frequency_rad_s=0.7)])
    system = NetworkSystem.build(graph, [2, 6], [4, 8], 1.7, 0.4, 3.0, [w, 2.0])
    for t in (0.0, 1.3, 7.9):
        eta = rng.normal(size=system.n + system.p)
        xdot, zdot = system.rhs_literal(t, eta[: system.n].copy(), eta[system.n:])
        compact = system.A_g @ eta + system.B_g @ system.inputs(t)
        np.testing.assert_allclose(np.concatenate([xdot, zdot]), compact, atol=1e-12)


def test_exact_and_adaptive_integrators_agree_on_time_varying_inputs():
    rng = np.random.default_rng(5)
    graph = G.random_tree(12, rng)
    w = Signal([S.StepTerm(type="step", value=2.0, time_s=3.0),
                S.SineTerm(type="sine", amplitude=1.0, frequency_rad_s=2.0, start_s=5.0, end_s=25.0),
                S.RampTerm(type="ramp", slope=0.1, time_s=30.0)])
    c = Signal([S.PiecewiseConstantTerm(type="piecewise_constant", points=[[0.0, 1.0], [12.5, -1.0]]),
                S.PiecewiseLinearTerm(type="piecewise_linear", points=[[20.0, 0.0], [35.0, 3.0]])])
    system = NetworkSystem(graph, (0,), (7,), 1.5, 0.8, c, (w,))
    eta0 = rng.uniform(-1, 1, system.n + 1)
    exact = dynamics.simulate(system, eta0, 40.0, 801, "exact")
    adaptive = dynamics.simulate(system, eta0, 40.0, 801, "adaptive", rtol=1e-11, atol=1e-12)
    assert np.max(np.abs(exact.eta - adaptive.eta)) < 1e-8
    # Corollary 1's bound holds along the run
    c1 = theory.corollary1(system, exact, eta0)
    assert np.all(np.abs(c1.e_tilde) <= c1.bound + 1e-9)


def test_corollary1_error_vanishes_for_constant_inputs_and_is_bounded_for_sines():
    graph = G.path_graph(6)
    eta0 = np.zeros(7)
    const = NetworkSystem.build(graph, [1], [6], 1.0, 1.0, 2.0, 3.0)
    traj = dynamics.simulate(const, eta0, 400.0, 401)
    c1 = theory.corollary1(const, traj, eta0)
    assert np.all(c1.ultimate == 0.0) and np.abs(c1.e_tilde[-1]).max() < 1e-9  # Remark 2: e~ -> 0
    w = Signal([S.ConstantTerm(type="constant", value=1.0), S.SineTerm(type="sine", amplitude=1.0)])
    wavy = NetworkSystem.build(graph, [1], [6], 1.0, 1.0, 2.0, w)
    traj = dynamics.simulate(wavy, eta0, 400.0, 4001)
    c1 = theory.corollary1(wavy, traj, eta0)
    assert np.all(np.abs(c1.e_tilde) <= c1.bound + 1e-9)
    tail = np.abs(c1.e_tilde[-500:]).max(axis=0)
    assert np.all(tail <= c1.ultimate + 1e-9) and tail.max() > 0.1  # not trivially satisfied
    ss = theory.periodic_steady_state(wavy, traj.t, 0.0)
    assert np.max(np.abs(ss[-500:] - traj.x[-500:])) < 1e-8


def test_unique_path_test_against_enumeration():
    rng = np.random.default_rng(6)
    for _ in range(60):
        n = int(rng.integers(3, 9))
        graph = G.random_connected(n, int(rng.integers(0, 4)), rng)
        a, b = (int(v) for v in rng.choice(n, 2, replace=False))
        assert graph.has_unique_path(a, b) == (graph.count_simple_paths(a, b) == 1)
