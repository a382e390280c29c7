"""The pure-math controller package mjbench.control against thesis Sec. 2.2-2.6.

Equation, table and assumption numbers are those of the thesis (Yildirim 2019):
projection eq. 2.1-2.2, reference model eq. 2.6-2.12, gamma_i eq. 2.13-2.14, condition
(2.15), control law (2.17), integrator (2.19), weight update (2.20), Table 2.1 (the law),
Table 2.4 (gains). Expected numbers not printed in the thesis (slowest eigenvalues,
rho(F A) of the chain and ring) are checked against independent computations here.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg
import scipy.optimize
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from mjbench.control import (
    TABLE_2_4,
    THESIS_AGENT_KINDS,
    AgentDesign,
    CommunicationGraph,
    DistributedAdaptiveAgent,
    bias_and_state,
    chain,
    check_agent,
    check_network,
    convex_bound_function,
    convex_bound_gradient,
    hinf_norm,
    hinf_norm_and_peak,
    lqr_gains,
    lyapunov_P,
    proj,
    proj_m,
    reference_model_matrices,
    ring,
    table_2_4_gains,
)
from mjbench.platform.design_model import design_model
from mjbench.platform.parameters import LONG_PENDULUM, MEDIUM_PENDULUM, CartParameters, MotorParameters

NAMES = ("agent1", "agent2", "agent3")
PENDULUM_OF_KIND = {"long": LONG_PENDULUM, "none": None, "medium": MEDIUM_PENDULUM}
HYPOTHESIS = settings(max_examples=60, deadline=None, derandomize=True)


def _model(kind):
    return design_model(CartParameters(), MotorParameters(), PENDULUM_OF_KIND[kind])


@pytest.fixture(scope="module")
def thesis_designs():
    """Agent name -> AgentDesign with the design model and the Table 2.4 gains."""
    out = {}
    for name, kind in zip(NAMES, THESIS_AGENT_KINDS):
        m, g = _model(kind), table_2_4_gains(kind)
        out[name] = AgentDesign(A=m.A, B=m.B, C=m.C, K1=g.K1, K2=g.K2)
    return out


def _zoh(A, B, dt):
    n = A.shape[0]
    M = np.zeros((n + 1, n + 1))
    M[:n, :n], M[:n, n:] = A, B
    E = scipy.linalg.expm(M * dt)
    return E[:n, :n], E[:n, n]


# --- graph (Sec. 2.2, Assumption 4, F below eq. 2.9) -----------------------------------


def test_chain_matrices_and_rho_zero():
    g = chain(NAMES)
    np.testing.assert_array_equal(g.adjacency, [[0, 0, 0], [1, 0, 0], [0, 1, 0]])
    np.testing.assert_array_equal(g.in_degree, [0, 1, 1])
    np.testing.assert_array_equal(g.leader_gains, [1, 0, 0])
    np.testing.assert_array_equal(g.F, np.eye(3))
    assert g.in_neighbours("agent3") == ("agent2",) and g.in_weights("agent3") == (1.0,)
    assert g.in_neighbours(0) == () and g.leader_gain("agent1") == 1 and g.leader_gain("agent2") == 0
    assert g.rho_FA() == pytest.approx(0.0, abs=1e-12)
    assert g.satisfies_assumption4
    g.check_assumption4()


def test_ring_rho_is_cube_root_of_half():
    g = ring(NAMES)
    np.testing.assert_array_equal(g.adjacency, [[0, 0, 1], [1, 0, 0], [0, 1, 0]])
    np.testing.assert_allclose(np.diag(g.F), [0.5, 1.0, 1.0])
    assert g.rho_FA() == pytest.approx(0.5 ** (1.0 / 3.0), rel=1e-12)
    assert g.satisfies_assumption4


def test_weighted_edges_enter_A_d_and_F():
    edges = [("agent1", "agent2", 2.0), ("agent3", "agent2", 0.5), ("agent1", "agent3")]
    g = CommunicationGraph.from_edges(NAMES, edges, ["agent1"])
    assert g.adjacency[1, 0] == 2.0 and g.adjacency[1, 2] == 0.5
    assert g.in_degree[1] == 2.5
    assert g.F[1, 1] == pytest.approx(1.0 / 2.5)
    assert g.in_neighbours("agent2") == ("agent1", "agent3") and g.in_weights("agent2") == (2.0, 0.5)


@pytest.mark.parametrize(
    "edges, leaders, message",
    [
        ([("agent1", "agent1")], ["agent1"], "self loop"),
        ([("agent1", "agentX")], ["agent1"], "unknown agent 'agentX'"),
        ([("agent1", "agent2")], ["agentY"], "unknown agents"),
        ([("agent1", "agent2"), ("agent1", "agent2")], ["agent1"], "repeated edge"),
        ([("agent1", "agent2", -1.0)], ["agent1"], "weight"),
        ([("agent1", "agent2")], ["agent1"], r"agent3.*receive from nobody"),
    ],
)
def test_graph_rejects_bad_input_with_clear_messages(edges, leaders, message):
    with pytest.raises(ValueError, match=message):
        CommunicationGraph.from_edges(NAMES, edges, leaders)


def test_assumption4_detects_agents_the_leader_cannot_reach():
    # leader -> agent1; agent2 <-> agent3 hear each other but nobody reaches them.
    g = CommunicationGraph.from_edges(NAMES, [("agent2", "agent3"), ("agent3", "agent2")], ["agent1"])
    assert g.unreachable_from_leader() == ("agent2", "agent3")
    assert not g.satisfies_assumption4
    with pytest.raises(ValueError, match=r"Assumption 4.*agent2.*agent3"):
        g.check_assumption4()
    assert g.rho_FA() == pytest.approx(1.0)


# --- reference model design with Table 2.4 (eq. 2.6-2.15) ------------------------------


def _loop_transfer(d):
    """g_i(s) = y_ri / mu_i of eq. 2.10-2.12, built here from (A, B, C, K1, K2) by hand (not with
    mjbench's reference_model_matrices) and turned into a polynomial pair by scipy.signal.ss2tf."""
    import scipy.signal

    A, B, C = np.asarray(d.A), np.asarray(d.B), np.asarray(d.C)
    n = A.shape[0]
    K1, K2 = np.asarray(d.K1, dtype=float).reshape(1, n), np.asarray(d.K2, dtype=float).reshape(1, 1)
    A_f = np.block([[A - B @ K1, -B @ K2], [C, np.zeros((1, 1))]])  # eq. 2.6, 2.10
    B_f = np.vstack([np.zeros((n, 1)), [[-1.0]]])
    C_f = np.hstack([C, np.zeros((1, 1))])
    num, den = scipy.signal.ss2tf(A_f, B_f, C_f, np.zeros((1, 1)))
    return np.trim_zeros(num[0], "f"), den


def _slowest_root(poly) -> complex:
    roots = np.roots(poly)
    return roots[np.argmax(roots.real)]


def test_table_2_4_gives_hurwitz_A_f_and_gamma_one(thesis_designs):
    """Sec. 2.6: the Table 2.4 gains make every A_fi Hurwitz; gamma_i = 1 (REFERENCE Sec. 2)."""
    for name, d in thesis_designs.items():
        r = check_agent(name, d.A, d.B, d.C, d.K1, d.K2)
        assert r.A_f_hurwitz, r.violations()
        assert abs(r.gamma - 1.0) < 1e-6
        assert r.assumption5 and r.assumption6 and r.assumption7
        assert r.violations() == []
        assert r.P_min_eigenvalue > 0.0
        # every digit against an independent computation: the roots of det(sI - A_f), the
        # denominator scipy.signal.ss2tf gives (-0.4272, -0.4532, -0.4501 1/s for agents 1-3)
        num, den = _loop_transfer(d)
        independent = _slowest_root(den)
        assert independent.imag == 0.0
        assert r.slowest_eigenvalue.real == pytest.approx(independent.real, rel=1e-7)
        assert r.slowest_eigenvalue.imag == 0.0
        assert num[-1] / den[-1] == pytest.approx(1.0, rel=1e-9)  # integral action: g_i(0) = 1 (so gamma_i >= 1)
    # REFERENCE prints two digits: "the slowest mode ... is -0.43 1/s, that of A_f1".
    r1 = check_agent("agent1", *(getattr(thesis_designs["agent1"], k) for k in ("A", "B", "C", "K1", "K2")))
    assert r1.slowest_eigenvalue.real == pytest.approx(-0.43, abs=0.005)
    slowest = {name: _slowest_root(_loop_transfer(d)[1]).real for name, d in thesis_designs.items()}
    assert max(slowest, key=slowest.get) == "agent1"  # "that of A_f1"


def test_gamma_agrees_with_a_dense_frequency_grid(thesis_designs):
    """eq. 2.14 independently: a log grid plus w = 0 gives a lower bound within 1e-9."""
    for d in thesis_designs.values():
        m = reference_model_matrices(d.A, d.B, d.C, d.K1, d.K2)
        w = np.concatenate(([0.0], np.logspace(-4, 4, 4000)))
        grid = max(abs((m.C_f @ np.linalg.solve(1j * wk * np.eye(len(m.A_f)) - m.A_f, m.B_f))[0, 0]) for wk in w)
        gamma = hinf_norm(m.A_f, m.B_f, m.C_f)
        assert grid <= gamma * (1 + 1e-9)
        assert gamma - grid < 1e-9


@pytest.mark.parametrize("zeta", [0.05, 0.2, 0.5, 0.9])
def test_hinf_norm_of_a_second_order_system_matches_the_formula(zeta):
    """G(s) = wn^2 / (s^2 + 2 zeta wn s + wn^2): peak 1/(2 zeta sqrt(1 - zeta^2)) if zeta < 1/sqrt 2."""
    wn = 7.0
    A = np.array([[0.0, 1.0], [-(wn**2), -2 * zeta * wn]])
    B = np.array([[0.0], [wn**2]])
    C = np.array([[1.0, 0.0]])
    gamma, w_peak = hinf_norm_and_peak(A, B, C)
    if zeta < 1 / math.sqrt(2):
        assert gamma == pytest.approx(1 / (2 * zeta * math.sqrt(1 - zeta**2)), rel=1e-9)
        assert w_peak == pytest.approx(wn * math.sqrt(1 - 2 * zeta**2), rel=1e-4)
    else:
        assert gamma == pytest.approx(1.0, rel=1e-12) and w_peak == 0.0


def test_condition_2_15_holds_for_chain_and_ring(thesis_designs):
    """Remark 2 / (2.15) with gamma_i = 1: chain 1 x 0 < 1, ring 1 x 0.794 < 1."""
    chain_report = check_network(chain(NAMES), thesis_designs)
    ring_report = check_network(ring(NAMES), thesis_designs)
    for report, rho in ((chain_report, 0.0), (ring_report, 0.5 ** (1 / 3))):
        assert report.violations() == []
        assert report.rho_FA == pytest.approx(rho, abs=1e-12)
        assert all(v < 1.0 for v in report.condition_2_15().values())
        assert report.coupled_hurwitz
    assert ring_report.condition_2_15()["agent1"] == pytest.approx(0.5 ** (1 / 3), rel=1e-6)
    # REFERENCE Sec. 2 prints two significant digits: slowest coupled mode -0.43 (chain: that
    # of A_f1), -0.077 (ring); so compare to those digits only, half a unit of the last one
    assert chain_report.coupled_slowest_eigenvalue.real == pytest.approx(-0.43, abs=0.005)
    assert ring_report.coupled_slowest_eigenvalue.real == pytest.approx(-0.077, abs=0.0005)
    # every digit against an independent computation from the loop transfer functions g_i = n_i / d_i
    # (scipy.signal.ss2tf): the chain's poles are those of the three d_i (-0.4272 1/s, A_f1's);
    # the ring's solve d_1 d_2 d_3 - F_11 a_13 n_1 n_2 n_3 = 0 with F_11 a_13 = 1/2 (-0.0774 1/s)
    (n1, d1), (n2, d2), (n3, d3) = (_loop_transfer(thesis_designs[name]) for name in NAMES)
    chain_poly = np.polymul(np.polymul(d1, d2), d3)
    ring_poly = np.polysub(chain_poly, 0.5 * np.polymul(np.polymul(n1, n2), n3))
    assert chain_report.coupled_slowest_eigenvalue.real == pytest.approx(_slowest_root(chain_poly).real, rel=1e-6)
    ring_slowest = _slowest_root(ring_poly)
    assert ring_slowest.imag == 0.0
    assert ring_report.coupled_slowest_eigenvalue.real == pytest.approx(ring_slowest.real, rel=1e-6)
    json.dumps(ring_report.to_dict(), allow_nan=False)


def test_a_destabilizing_gain_is_reported(thesis_designs):
    designs = dict(thesis_designs)
    d = designs["agent1"]
    flipped = d.K1.copy()
    flipped[0, 1] = -flipped[0, 1]  # wrong sign on the pendulum angle: the rod falls
    designs["agent1"] = AgentDesign(A=d.A, B=d.B, C=d.C, K1=flipped, K2=d.K2)
    r = check_agent("agent1", d.A, d.B, d.C, flipped, d.K2)
    assert not r.A_f_hurwitz and math.isinf(r.gamma)
    assert any("agent1: A_f is not Hurwitz" in v for v in r.violations())
    net = check_network(chain(NAMES), designs)
    assert any("not Hurwitz" in v for v in net.violations())
    assert not net.coupled_hurwitz
    text = json.dumps(net.to_dict(), allow_nan=False)
    assert "not Hurwitz" in text
    with pytest.raises(ValueError, match="not Hurwitz"):
        lyapunov_P(reference_model_matrices(d.A, d.B, d.C, flipped, d.K2).A_f)


def _resonant_cart_gains(zeta=0.1, wn=5.0, p=20.0):
    """Bare-cart K1, K2 placing A_f's poles at -p and wn, zeta: a resonant reference model."""
    m = _model("none")
    a, b = -m.A[1, 1], m.B[1, 0]
    # char. poly of A_f: s^3 + (a + b kv) s^2 + b kx s + b K2 = (s + p)(s^2 + 2 zeta wn s + wn^2)
    c2, c1, c0 = p + 2 * zeta * wn, 2 * zeta * wn * p + wn**2, p * wn**2
    return m, np.array([[c1 / b, (c2 - a) / b]]), np.array([[c0 / b]])


def test_condition_2_15_violation_is_reported_for_a_resonant_reference_model(thesis_designs):
    m, K1, K2 = _resonant_cart_gains()
    r = check_agent("agent2", m.A, m.B, m.C, K1, K2)
    assert r.A_f_hurwitz and r.gamma > 1.5
    designs = dict(thesis_designs, agent2=AgentDesign(A=m.A, B=m.B, C=m.C, K1=K1, K2=K2))
    assert check_network(chain(NAMES), designs).violations() == []  # rho = 0: (2.15) always holds
    v = check_network(ring(NAMES), designs).violations()
    assert len(v) == 1 and "agent agent2: condition (2.15) fails" in v[0]


def test_assumption_checks_catch_bad_plants():
    # Unstable mode the input cannot reach: Assumption 6 fails.
    A = np.diag([1.0, -1.0])
    B = np.array([[0.0], [1.0]])
    C = np.array([[1.0, 1.0]])
    r = check_agent("bad6", A, B, C, [[0.0, 1.0]], [[1.0]])
    assert not r.assumption6 and any("Assumption 6" in v for v in r.violations())
    # Output = velocity of a cart: a zero at s = 0, so Assumptions 5 and 7 fail.
    A = np.array([[0.0, 1.0], [0.0, -1.0]])
    C = np.array([[0.0, 1.0]])
    r = check_agent("bad7", A, B, C, [[1.0, 1.0]], [[1.0]])
    assert not r.assumption7 and not r.assumption5
    assert any("Assumption 7" in v for v in r.violations()) and any("Assumption 5" in v for v in r.violations())
    json.dumps(r.to_dict(), allow_nan=False)


def test_lyapunov_solution_residual_and_definiteness(thesis_designs):
    """Table 2.1: A_f^T P + P A_f = -Q with Q = I; P symmetric positive definite."""
    for d in thesis_designs.values():
        A_f = reference_model_matrices(d.A, d.B, d.C, d.K1, d.K2).A_f
        for Q in (None, np.diag(np.arange(1.0, len(A_f) + 1))):
            P = lyapunov_P(A_f, Q)
            Qm = np.eye(len(A_f)) if Q is None else Q
            residual = A_f.T @ P + P @ A_f + Qm
            assert np.linalg.norm(residual) < 1e-9 * max(1.0, np.linalg.norm(P))
            np.testing.assert_array_equal(P, P.T)
            assert np.linalg.eigvalsh(P).min() > 0.0


@pytest.mark.parametrize("kind", THESIS_AGENT_KINDS)
def test_lqr_gains_are_stabilizing_and_optimal(kind):
    """LQR on [[A, 0], [C, 0]], [B; 0] (the thesis' design route, Sec. 2.6)."""
    m = _model(kind)
    n = m.A.shape[0]
    Q = np.diag(np.arange(1.0, n + 2) * 10.0)
    R = np.array([[0.5]])
    K1, K2 = lqr_gains(m.A, m.B, m.C, Q, R)
    assert K1.shape == (1, n) and K2.shape == (1, 1)
    Abar = np.block([[m.A, np.zeros((n, 1))], [m.C, np.zeros((1, 1))]])
    Bbar = np.vstack([m.B, [[0.0]]])
    K = np.hstack([K1, K2])
    Acl = Abar - Bbar @ K
    assert np.linalg.eigvals(Acl).real.max() < 0.0
    np.testing.assert_allclose(Acl, reference_model_matrices(m.A, m.B, m.C, K1, K2).A_f, atol=1e-12)
    # Cost matrix of this K: Acl^T S + S Acl + Q + K^T R K = 0. K is optimal iff S solves the ARE
    # and K = R^-1 Bbar^T S.
    S = scipy.linalg.solve_continuous_lyapunov(Acl.T, -(Q + K.T @ R @ K))
    are = Abar.T @ S + S @ Abar - S @ Bbar @ np.linalg.solve(R, Bbar.T @ S) + Q
    assert np.linalg.norm(are) < 1e-7 * np.linalg.norm(S)
    np.testing.assert_allclose(np.linalg.solve(R, Bbar.T @ S), K, rtol=1e-7, atol=1e-9)


# --- projection operator (eq. 2.1-2.2) ---------------------------------------------------

THETA_MAX = 2.0
EPS = 0.01
vectors = arrays(np.float64, 5, elements=st.floats(-10, 10, allow_nan=False, allow_subnormal=False))
gamma_diagonals = arrays(np.float64, 5, elements=st.floats(0.05, 500.0))


def test_level_sets_of_f():
    """f = 0 at theta_max/sqrt(1+eps) (Assumption 1's bound), f = 1 at theta_max."""
    e = np.array([1.0, 0, 0, 0, 0])
    assert convex_bound_function(e * THETA_MAX / math.sqrt(1 + EPS), THETA_MAX, EPS) == pytest.approx(0.0, abs=1e-12)
    assert convex_bound_function(e * THETA_MAX, THETA_MAX, EPS) == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(convex_bound_gradient(e, THETA_MAX, EPS), e * 2 * (1 + EPS) / (EPS * THETA_MAX**2))


@HYPOTHESIS
@given(direction=vectors, radius=st.floats(0.0, 0.9999), y=vectors, gamma=gamma_diagonals)
def test_proj_returns_y_inside_the_set(direction, radius, y, gamma):
    norm = np.linalg.norm(direction)
    theta = direction / norm * radius * THETA_MAX / math.sqrt(1 + EPS) if norm > 1e-9 else np.zeros(5)
    np.testing.assert_array_equal(proj(theta, y, np.diag(gamma), THETA_MAX, EPS), y)


@HYPOTHESIS
@given(direction=vectors, radius=st.floats(0.996, 1.2), y=vectors, gamma=gamma_diagonals)
def test_proj_in_the_boundary_layer(direction, radius, y, gamma):
    """f > 0: inward y unchanged; outward y gets grad f^T Proj = (1 - f) grad f^T y (<= 0 for f >= 1)."""
    norm = np.linalg.norm(direction)
    assume(norm > 1e-6 and np.linalg.norm(y) > 1e-12)
    theta = direction / norm * radius * THETA_MAX
    f = convex_bound_function(theta, THETA_MAX, EPS)
    assert f > 0.0
    g = convex_bound_gradient(theta, THETA_MAX, EPS)
    p = proj(theta, y, np.diag(gamma), THETA_MAX, EPS)
    if g @ y <= 0.0:
        np.testing.assert_array_equal(p, y)
    else:
        scale = np.linalg.norm(g) * np.linalg.norm(y) * (1 + np.max(gamma) / np.min(gamma))
        assert g @ p == pytest.approx((1 - f) * (g @ y), abs=1e-9 * scale)
        if f >= 1.0:
            assert g @ p <= 1e-9 * scale


def test_proj_on_the_boundary_with_outward_y_stops_the_growth_of_f():
    theta = np.array([THETA_MAX, 0, 0, 0, 0])  # f = 1
    Gamma = np.diag([420.0, 350, 350, 350, 350])
    y = np.array([3.0, -1.0, 2.0, 0.5, 0.0])
    p = proj(theta, y, Gamma, THETA_MAX, EPS)
    g = convex_bound_gradient(theta, THETA_MAX, EPS)
    assert g @ y > 0.0
    assert g @ p <= 1e-12 * np.linalg.norm(g) * np.linalg.norm(y)
    assert not np.allclose(p, y)


@HYPOTHESIS
@given(theta=vectors, star_dir=vectors, star_r=st.floats(0.0, 1.0), y=vectors, gamma=gamma_diagonals)
def test_proj_lyapunov_inequality(theta, star_dir, star_r, y, gamma):
    """(theta - theta*)^T Gamma^-1 (Proj(theta, y) - y) <= 0 for f(theta*) <= 0 (proof of Theorem 3, [15])."""
    norm = np.linalg.norm(star_dir)
    star = star_dir / norm * star_r * THETA_MAX / math.sqrt(1 + EPS) if norm > 1e-9 else np.zeros(5)
    theta = theta * (1.5 * THETA_MAX / 10.0)  # spread over the inside, the layer and beyond
    G = np.diag(gamma)
    p = proj(theta, y, G, THETA_MAX, EPS)
    value = (theta - star) @ np.linalg.solve(G, p - y)
    assert value <= 1e-9 * (1 + np.linalg.norm(theta) * np.linalg.norm(y) / np.min(gamma))


def _euler_projection_run(theta0, ys, Gamma, h):
    theta = theta0.copy()
    norms, speeds = [np.linalg.norm(theta)], []
    for y in ys:
        v = proj(theta, y, Gamma, THETA_MAX, EPS)
        theta = theta + h * v
        norms.append(np.linalg.norm(theta))
        speeds.append(np.linalg.norm(v))
    return np.array(norms), max(speeds)


def _outward_inputs(theta0, seed, steps):
    """y_k = outward unit direction of theta0 + 0.5 N(0, I): pushes theta out, then slides it."""
    out = theta0 / np.linalg.norm(theta0)
    return out + 0.5 * np.random.default_rng(seed).normal(size=(steps, 5))


@HYPOTHESIS
@given(
    start=arrays(np.float64, 5, elements=st.floats(-1, 1)),
    radius=st.floats(0.9, 1.0),
    gamma_shape=arrays(np.float64, 5, elements=st.floats(1.0, 20.0)),
    gamma_scale=st.floats(0.05, 25.0),
    seed=st.integers(0, 2**31 - 1),
)
def test_euler_integration_of_the_projection_stays_in_the_ball(start, radius, gamma_shape, gamma_scale, seed):
    """theta' = Proj(theta, y) by forward Euler from ||theta0|| <= theta_max (eq. 2.1).

    Continuous time: f <= 1, i.e. ||theta|| <= theta_max (projection module docstring).
    Euler with step h: ||theta_k||^2 <= (theta_max + h V)^2 + k h^2 V^2, V = max ||theta'||,
    for steps inside the stability limit h ||y|| <= eps theta_max / 4 used here. With
    cond(Gamma) <= 20 (Table 2.4: at most 16) the largest norm is then theta_max to within
    1e-3 relative; for very ill-conditioned Gamma the tangential part of the correction
    makes V, and the step error, larger.
    """
    gamma = gamma_shape * gamma_scale
    assume(np.linalg.norm(start) > 0.1)
    steps = 400
    theta0 = start / np.linalg.norm(start) * radius * THETA_MAX
    ys = _outward_inputs(theta0, seed, steps)
    h = EPS * THETA_MAX / (4.0 * np.max(np.linalg.norm(ys, axis=1)))
    norms, V = _euler_projection_run(theta0, ys, np.diag(gamma), h)
    k = np.arange(steps + 1)
    bound = np.sqrt((THETA_MAX + h * V) ** 2 + k * (h * V) ** 2)
    assert np.all(norms <= bound * (1 + 1e-12))
    assert norms.max() <= THETA_MAX * (1 + 1e-3)
    assert norms.max() > THETA_MAX / math.sqrt(1 + EPS)  # the projection was exercised


def test_euler_bound_test_can_fail_without_projection():
    """Sanity of the test above: the same run with Proj replaced by y leaves the ball."""
    theta0 = np.array([0.9 * THETA_MAX, 0, 0, 0, 0])
    ys = _outward_inputs(theta0, 0, 400)
    h = EPS * THETA_MAX / (4.0 * np.max(np.linalg.norm(ys, axis=1)))
    theta = theta0 + h * ys.sum(axis=0)
    assert np.linalg.norm(theta) > 1.1 * THETA_MAX


def test_single_large_euler_steps_of_the_projection_diverge():
    """Why the agent sub-steps W_hat: h ||y|| = 40 eps theta_max makes plain Euler blow up."""
    theta = np.array([0.95 * THETA_MAX, 0, 0, 0, 0])
    y = np.array([1.0, 0.3, 0, 0, 0]) / math.hypot(1.0, 0.3)
    h = 40 * EPS * THETA_MAX
    with np.errstate(all="ignore"):
        for _ in range(200):
            theta = theta + h * proj(theta, y, np.eye(5), THETA_MAX, EPS)
    assert not np.linalg.norm(theta) < 10 * THETA_MAX


def test_proj_m_is_column_wise():
    rng = np.random.default_rng(0)
    Theta = rng.normal(size=(5, 3)) * 1.2
    Theta[:, 1] *= THETA_MAX / np.linalg.norm(Theta[:, 1])  # one column on the boundary
    Y = rng.normal(size=(5, 3)) * 10
    G = np.diag([5.0, 4, 3, 2, 1])
    out = proj_m(Theta, Y, G, THETA_MAX, EPS)
    for j in range(3):
        np.testing.assert_array_equal(out[:, j], proj(Theta[:, j], Y[:, j], G, THETA_MAX, EPS))
    with pytest.raises(ValueError):
        proj_m(Theta, Y[:, :2], G, THETA_MAX, EPS)


# --- the agent law (Table 2.1) -----------------------------------------------------------


def _agent(kind, mode="zoh"):
    m = _model(kind)
    return m, DistributedAdaptiveAgent.from_gains(m.A, m.B, m.C, TABLE_2_4[kind], reference_discretization=mode)


def test_basis_and_control_law_formula():
    """sigma of Table 2.4 and u = -K1 x - K2 z - W_hat^T sigma(x) (eq. 2.17)."""
    np.testing.assert_array_equal(bias_and_state([0.1, 0.2, 0.3, 0.4]), [1, 0.1, 0.2, 0.3, 0.4])
    np.testing.assert_array_equal(bias_and_state([0.1, 0.2]), [1, 0.1, 0.2])
    m, agent = _agent("long")
    g = TABLE_2_4["long"]
    x = np.array([0.05, -0.02, 0.1, 0.3])
    W = np.array([[0.3], [-0.2], [0.1], [0.4], [-0.5]])
    agent.reset(z=0.7, W_hat=W)
    nominal = float(-(g.K1 @ x)[0] - g.k2 * 0.7)
    assert agent.control(x, [], 0.1, [], 1, False) == pytest.approx(nominal, rel=1e-14)
    adaptive = float(W[:, 0] @ bias_and_state(x))
    assert agent.control(x, [], 0.1, [], 1, True) == pytest.approx(nominal - adaptive, rel=1e-14)


def test_agent_uses_y0_only_with_a_leader_link_and_checks_messages():
    _, agent = _agent("none")
    x = np.zeros(2)
    with pytest.raises(ValueError, match="must not be given y0"):
        agent.control(x, [0.0], 0.1, [1.0], 0, True)
    with pytest.raises(ValueError, match="needs the leader output"):
        agent.advance(1e-3, x, [], None, [], 1, True)
    with pytest.raises(ValueError, match="weights"):
        agent.advance(1e-3, x, [0.0, 0.1], None, [1.0], 0, True)
    with pytest.raises(ValueError, match="receives from nobody"):
        agent.advance(1e-3, x, [], None, [], 0, True)
    # mu of eq. 2.10: (sum_j a_ij y_rj + k_i y0) / (d_i + k_i)
    assert agent.mu([0.2, 0.4], 0.9, [1.0, 2.0], 1) == pytest.approx((0.2 + 0.8 + 0.9) / 4.0)


@pytest.mark.parametrize("mode", ["zoh", "sampled_loop"])
def test_weights_do_not_move_when_xi_tilde_is_zero(mode):
    """eq. 2.20: W_hat' is proportional to xi~ = [x - x_r; z - z_r]."""
    _, agent = _agent("medium", mode)
    xr = np.array([0.03, 0.01, -0.2, 0.1])
    W = np.full((5, 1), 0.2)
    agent.reset(xr=xr, zr=0.4, z=0.4, W_hat=W)
    np.testing.assert_array_equal(agent.weight_rate(xr), np.zeros((5, 1)))
    agent.advance(1e-3, xr, [], 0.1, [], 1, True)
    np.testing.assert_array_equal(agent.W_hat, W)


def _simulate_network(graph, mode, seconds, dt, adaptation_on, y0=0.1, disturbance=None):
    """Nominal linear plants (exact ZOH of (A, B), u held) under the Table 2.1 law."""
    kinds = dict(zip(graph.names, THESIS_AGENT_KINDS))
    models, agents, plants, xs = {}, {}, {}, {}
    for name in graph.names:
        models[name], agents[name] = _agent(kinds[name], mode)
        plants[name] = _zoh(models[name].A, models[name].B, dt)
        xs[name] = np.zeros(models[name].A.shape[0])
    worst = {n: 0.0 for n in graph.names}
    for _ in range(int(round(seconds / dt))):
        messages = {n: agents[n].y_ref for n in graph.names}  # step 1: all messages first
        for n in graph.names:
            args = (
                [messages[j] for j in graph.in_neighbours(n)],
                y0 if graph.leader_gain(n) else None,
                graph.in_weights(n),
                graph.leader_gain(n),
                adaptation_on,
            )
            u = agents[n].control(xs[n], *args)
            agents[n].advance(dt, xs[n], *args)
            if disturbance is not None:
                u += disturbance(n, xs[n])
            Ad, Bd = plants[n]
            xs[n] = Ad @ xs[n] + Bd * u
            worst[n] = max(worst[n], abs(xs[n][0] - agents[n].y_ref))
    return agents, xs, worst


def test_nominal_plant_tracks_its_reference_model_exactly():
    """Remark 3 with Delta = 0: y~ = 0 and W_hat stays 0 when the plant is the design model,
    simulated by the same exact ZOH as the sampled-loop reference model (exact up to
    floating-point round-off, which the Gamma_W of Table 2.4 turns into W_hat ~ 1e-13)."""
    agents, xs, worst = _simulate_network(chain(NAMES), "sampled_loop", seconds=3.0, dt=1e-3, adaptation_on=True)
    for n in NAMES:
        assert worst[n] < 1e-12
        np.testing.assert_allclose(agents[n].W_hat, 0.0, atol=1e-10)  # round-off of xi~ ~ 1e-16 only
        assert np.max(np.abs(agents[n].xi_tilde(xs[n]))) < 1e-12
    assert agents["agent3"].y_ref > 1e-3  # the step reached the end of the chain


def test_zoh_reference_model_differs_from_the_sampled_plant_only_at_order_dt():
    """The continuous reference model (exact ZOH, mu held) vs a plant whose u is held: y~ = O(dt)."""
    graph = CommunicationGraph.from_edges(("agent1",), [], ["agent1"])
    worst = [_simulate_network(graph, "zoh", 3.0, dt, False)[2]["agent1"] for dt in (2e-3, 1e-3)]
    assert worst[1] < 1e-4 * 0.1 / 0.1  # below 1e-4 m for a 0.1 m leader step at 1 kHz
    assert worst[0] / worst[1] == pytest.approx(2.0, rel=0.1)


def test_reference_steady_state_output_equals_the_leader():
    """Integral action: with a constant y0 and k_i = 1, y_r -> y0 (Remark 1)."""
    y0 = 0.1
    for kind in THESIS_AGENT_KINDS:
        m = _model(kind)
        g = TABLE_2_4[kind]
        rm = reference_model_matrices(m.A, m.B, m.C, g.K1, g.K2)
        # equilibrium of (2.11) with mu = y0, independent of the agent class
        xi_star = -np.linalg.solve(rm.A_f, rm.B_f[:, 0] * y0)
        assert float(rm.C_f[0] @ xi_star) == pytest.approx(y0, rel=1e-12)
        np.testing.assert_allclose(rm.A_m @ xi_star[:-1] + rm.B_m[:, 0] * xi_star[-1], 0.0, atol=1e-12)
        # the agent's discretized reference model against an ODE solution of (2.6)-(2.7)
        agent = DistributedAdaptiveAgent.from_gains(m.A, m.B, m.C, g)
        dt = 0.01
        for _ in range(300):
            agent.advance(dt, np.zeros(m.A.shape[0]), [], y0, [], 1, False)
        ode = scipy.integrate.solve_ivp(
            lambda t, xi: rm.A_f @ xi + rm.B_f[:, 0] * y0, (0.0, 3.0), np.zeros(len(rm.A_f)), rtol=1e-11, atol=1e-13
        )
        np.testing.assert_allclose(np.append(agent.xr, agent.zr), ode.y[:, -1], atol=1e-9)
        for _ in range(5700):  # to t = 60 s: e^(-0.43 * 60) ~ 1e-11
            agent.advance(dt, np.zeros(m.A.shape[0]), [], y0, [], 1, False)
        assert agent.y_ref == pytest.approx(y0, abs=1e-8)


def test_adaptation_removes_a_constant_matched_uncertainty():
    """Remark 3: constant W, bias in sigma, no unmatched disturbance -> xi~ -> 0.

    The plant gets Delta = W^T sigma with W = [0.5 V, 0, ...] (a constant input offset).
    Without adaptation the integrator z absorbs it (y -> y0 still), leaving z - z_r =
    0.5 / K2 = -0.025 m s; with adaptation xi~ -> 0 and W_hat^T sigma(x) -> 0.5 V while
    ||W_hat|| stays within W_max.
    """
    graph = CommunicationGraph.from_edges(("agent1",), [], ["agent1"])
    offset = lambda name, x: 0.5  # noqa: E731
    runs = {on: _simulate_network(graph, "sampled_loop", 20.0, 2e-3, on, disturbance=offset) for on in (False, True)}
    xi_off = runs[False][0]["agent1"].xi_tilde(runs[False][1]["agent1"])
    agent, x = runs[True][0]["agent1"], runs[True][1]["agent1"]
    assert xi_off[-1] == pytest.approx(0.5 / TABLE_2_4["long"].k2, rel=0.01)
    assert np.linalg.norm(agent.xi_tilde(x)) < 0.02 * np.linalg.norm(xi_off)
    assert float(agent.W_hat[:, 0] @ agent.sigma(x)) == pytest.approx(0.5, abs=0.01)
    assert np.linalg.norm(agent.W_hat) <= TABLE_2_4["long"].w_max * (1 + 1e-3)


@pytest.mark.parametrize("kind", ["long", "medium"])
def test_weight_substeps_follow_the_continuous_projection_under_a_large_error(kind):
    """A large held xi~ (dt ||Y|| ~ 8 eps W_max per 1 ms period): the agent's sub-stepped
    Euler of eq. 2.20 matches a 40x finer Euler integration to 5e-4, W_hat reaches the bound
    and never exceeds W_max."""
    g = TABLE_2_4[kind]
    _, agent = _agent(kind)
    x = np.array([0.05, 0.1, 0.5, 2.0])  # xi~ = [x; 0] with x_r = 0, held every period
    Y = agent.weight_update_input(x)
    assert 1e-3 * np.linalg.norm(Y) > 5 * EPS * g.w_max  # a single Euler step would be too long
    W_fine = np.zeros((5, 1))
    fine_steps = int(np.ceil(1e-3 * np.linalg.norm(Y) / (0.01 * EPS * g.w_max)))
    worst, norms = 0.0, []
    for _ in range(40):
        agent.advance(1e-3, x, [], 0.0, [], 1, True)
        agent.reset(xr=np.zeros(4), zr=0.0, z=0.0, W_hat=agent.W_hat)  # hold xi~
        for _ in range(fine_steps):
            W_fine = W_fine + (1e-3 / fine_steps) * proj_m(W_fine, Y, g.Gamma_W, g.w_max, g.eps)
        worst = max(worst, float(np.abs(agent.W_hat - W_fine).max()))
        norms.append(np.linalg.norm(agent.W_hat))
    assert worst < 5e-4
    assert max(norms) <= g.w_max * (1 + 1e-12)
    assert norms[-1] > g.w_max / math.sqrt(1 + EPS)


def test_the_batched_frequency_sweep_equals_one_solve_per_frequency():
    """hinf_norm's starting grid is evaluated in one batched solve; it must give the numbers of
    one solve per frequency (so the design report is unchanged)."""
    from mjbench.control.design import _sigma_max, _sigma_max_many

    rng = np.random.default_rng(0)
    for n, m in ((3, 1), (5, 1), (4, 2)):
        A = rng.normal(size=(n, n)) - 3 * np.eye(n)
        B, C = rng.normal(size=(n, m)), rng.normal(size=(m, n))
        ws = np.logspace(-3, 3, 50)
        assert _sigma_max_many(A, B, C, ws) == [_sigma_max(A, B, C, w) for w in ws]
