"""The L1 adaptive law (mjbench/laws/l1_adaptive.py) against independent computations, no MuJoCo.

The plant is the agent's OWN nominal model discretized exactly here (scipy.signal.cont2discrete,
zero-order hold at T) with a known matched uncertainty added to the held voltage,
x+ = A_d x + B_d (u + d(x)), d(x) = theta^T [1, x] (a constant input disturbance d0, or a
state-dependent one), driven by the law alone (one agent that hears the leader, y0 held). The
test keeps its own integrator z+ = z + T (C x - y0), its own P (scipy's Lyapunov solver on A_f
written out here) and its own filter (scipy.signal.dlsim of C(s) discretized by scipy).

Closed forms and textbook results checked:

* on the nominal plant the law is the nominal law u = -K1 x - K2 z to round-off (theta_hat ~ 0);
* the Lyapunov bound of the fast adaptation, sqrt(xi~^T P xi~) <= ||theta~(0)|| / sqrt(gamma)
  (V = xi~^T P xi~ + theta~^T theta~ / gamma is non-increasing, Hovakimyan and Cao Lemma 2.2.1),
  and its 1/sqrt(gamma) scaling over three gains;
* u_ad is -theta_hat^T sigma through C(s) = omega_c / (s + omega_c) (scipy's ZOH of C(s));
* a constant input disturbance is cancelled by u_ad, and the output follows the reference model
  (the nominal law's integrator rejects it only in steady state, with z away from z_r);
* the projection keeps ||theta_hat|| <= theta_max when the disturbance is larger than that;
* ||G||_L1 of G(s) = (sI - A_f)^-1 Bbar (1 - C(s)) against scipy.signal.impulse, and the
  L1-norm condition refuses exactly the settings with lambda >= 1.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg
import scipy.signal

from mjbench.laws.api import AdaptationSchedule, Inputs, LawError
from mjbench.laws.build import agent_contexts
from mjbench.laws.l1_adaptive import L1AdaptiveLaw
from mjbench.laws.registry import get_law, instantiate
from mjbench.scenario import load_scenario

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def contexts():
    return agent_contexts(load_scenario(REPO / "scenarios" / "paper.yaml"))


def alone(context, mode="on", switch_time_s=0.0):
    """The agent with the leader as its only in-neighbour, on the given adaptation schedule."""
    return dataclasses.replace(context, in_neighbours=(), in_weights=(), hears_leader=True,
                               adaptation=AdaptationSchedule(mode, switch_time_s))


def matrices(context):
    """A_f, Bbar of eq. 2.10-2.12 written out, and P of A_f^T P + P A_f = -q I (scipy)."""
    A, B, C = (np.asarray(m, dtype=float) for m in (context.A, context.B, context.C))
    K1, K2 = np.asarray(context.K1, dtype=float).reshape(1, -1), np.asarray(context.K2, dtype=float).reshape(1, 1)
    A_f = np.block([[A - B @ K1, -B @ K2], [C, np.zeros((1, 1))]])
    Bbar = np.vstack([B, [[0.0]]])
    P = scipy.linalg.solve_continuous_lyapunov(A_f.T, -context.lyapunov_q_scale * np.eye(A.shape[0] + 1))
    return A_f, Bbar, P


def simulate(context, law, steps, disturbance=lambda x: 0.0, y0=0.0):
    """The law in the loop of the exactly discretized nominal plant plus d(x) on the held voltage."""
    A, B, C = (np.asarray(m, dtype=float) for m in (context.A, context.B, context.C))
    T = context.period_s
    A_d, B_d, *_ = scipy.signal.cont2discrete((A, B, C, np.zeros((1, 1))), T, method="zoh")
    n = A.shape[0]
    x, z = np.zeros(n), 0.0
    out = {key: [] for key in ("u", "y", "y_r", "z", "z_r", "theta", "u_ad", "f", "e", "xi_hat", "x")}
    for k in range(steps):
        xi_hat = law.xi_hat.copy()
        command = law.step(Inputs(k * T, x.copy(), (), y0))
        log = law.log()
        sigma = np.concatenate([[1.0], x])
        out["u"].append(command.voltage_v)
        out["y"].append(float(C[0] @ x))
        out["y_r"].append(command.reference_m)
        out["z"].append(z)
        out["theta"].append(log["theta_hat"])
        out["u_ad"].append(log["u_ad"])
        out["f"].append(float(log["theta_hat"] @ sigma))
        out["e"].append(np.concatenate([x, [z]]) - (xi_hat if k else np.concatenate([x, [z]])))
        out["x"].append(x.copy())
        z_r = log["z_r"]
        x = A_d @ x + B_d[:, 0] * (command.voltage_v + disturbance(x))
        z = z + T * (float(C[0] @ out["x"][-1]) - y0)
        out["z_r"].append(z_r)
    return {key: np.array(value) for key, value in out.items()}


def nominal_run(context, steps, disturbance=lambda x: 0.0, y0=0.0):
    """u = -K1 x - K2 z alone on the same plant (the test's own loop)."""
    A, B, C = (np.asarray(m, dtype=float) for m in (context.A, context.B, context.C))
    T = context.period_s
    A_d, B_d, *_ = scipy.signal.cont2discrete((A, B, C, np.zeros((1, 1))), T, method="zoh")
    K1, K2 = np.asarray(context.K1, dtype=float).reshape(-1), float(np.asarray(context.K2).reshape(()))
    x, z, u, y = np.zeros(A.shape[0]), 0.0, [], []
    for _ in range(steps):
        u.append(-K1 @ x - K2 * z)
        y.append(float(C[0] @ x))
        z_next = z + T * (y[-1] - y0)
        x = A_d @ x + B_d[:, 0] * (u[-1] + disturbance(x))
        z = z_next
    return np.array(u), np.array(y)


def made(context, **settings):
    law = L1AdaptiveLaw(**settings)
    law.setup(context)
    return law


@pytest.mark.parametrize("agent", ["agent1", "agent2", "agent3"])
def test_on_the_nominal_plant_the_law_is_the_nominal_law(contexts, agent):
    """3 s: the pendulum carts (agents 1 and 3) answer the 5 cm leader step slowly -- a
    right-half-plane zero of y/u at sqrt(g/l) (4.7 and 6.4 rad/s: the output first moves the wrong
    way) and A_f's slowest pole at -0.45 rad/s -- so after 0.8 s they have moved only 3-4 mm; by
    3 s each has moved more than 3 cm, enough for a wrong predictor to show as a learnt theta_hat."""
    context = alone(contexts[agent])
    steps = 3000
    run = simulate(context, made(context, adaptation_gain=1e5), steps, y0=0.05)
    u_nominal, y_nominal = nominal_run(context, steps, y0=0.05)
    assert np.abs(run["y"]).max() > 0.01  # the cart moved
    assert np.abs(run["theta"]).max() < 1e-9
    assert np.abs(run["u_ad"]).max() < 1e-9
    assert np.abs(run["u"] - u_nominal).max() < 1e-8 * np.abs(u_nominal).max()
    assert np.abs(run["e"]).max() < 1e-12


def _lyapunov_peak(context, gain, d0, steps=400):
    _, _, P = matrices(context)
    run = simulate(context, made(context, adaptation_gain=gain), steps, disturbance=lambda x: d0)
    e = run["e"]  # xi - xi_hat at the start of each period
    return float(np.sqrt(np.max(np.einsum("ki,ij,kj->k", e, P, e)))), run


@pytest.mark.parametrize("agent", ["agent1", "agent3"])
def test_the_predictor_error_is_below_the_lyapunov_bound_and_shrinks_as_one_over_sqrt_gamma(contexts, agent):
    """theta_hat(0) = 0, theta = [d0, 0, ...]: sqrt(xi~^T P xi~) <= d0 / sqrt(gamma) at all times,
    and the peak scales as 1 / sqrt(gamma) (ratio sqrt(10) per decade of gamma). The gains keep
    omega_a T = sqrt(gamma Bbar^T P Bbar) T <= 0.4, where the sampled loop is close to the
    continuous one (at gamma = 1e6, omega_a T = 1.3 for agent 3, the peak is 27 % above the bound)."""
    context = alone(contexts[agent])
    d0 = 0.5
    peaks = []
    for gain in (1e3, 1e4, 1e5):
        peak, run = _lyapunov_peak(context, gain, d0)
        assert 0.0 < peak <= 1.02 * d0 / math.sqrt(gain), gain  # 2 %: the sampled loop vs the continuous bound
        peaks.append(peak)
    assert abs(run["f"][-1] - d0) < 0.02 * d0  # after 0.4 s at 1e5, theta_hat^T sigma found the disturbance
    ratios = [peaks[0] / peaks[1], peaks[1] / peaks[2]]
    assert all(0.7 * math.sqrt(10.0) < r < 1.3 * math.sqrt(10.0) for r in ratios), ratios


def test_u_ad_is_minus_theta_sigma_through_the_first_order_lag(contexts):
    """u_ad(k) = the output of C(s) = omega_c / (s + omega_c), ZOH at T (scipy), driven by
    -theta_hat^T sigma(x) as the law formed it at each period; and the lag's time constant is
    1 / omega_c: after a step of the input, 1 - e^-1 of it after 1 / omega_c."""
    context = alone(contexts["agent3"])
    f_c = 15.0
    law = made(context, adaptation_gain=1e5, filter_bandwidth_hz=f_c, enforce_l1_condition=False)
    run = simulate(context, law, 600, disturbance=lambda x: 0.4 + 0.5 * x[1], y0=0.02)
    omega_c = 2.0 * math.pi * f_c
    Ad, Bd, Cd, Dd, _ = scipy.signal.cont2discrete(scipy.signal.tf2ss([omega_c], [1.0, omega_c]), context.period_s,
                                                   method="zoh")
    _, expected, _ = scipy.signal.dlsim((Ad, Bd, Cd, Dd, context.period_s), -run["f"])
    assert np.abs(run["u_ad"]).max() > 0.3
    assert np.allclose(run["u_ad"], expected[:, 0], rtol=0.0, atol=1e-12)
    # the step response of the same discrete filter: 1 - exp(-1) at t = 1 / omega_c (to the sample)
    k = round(1.0 / omega_c / context.period_s)
    _, step = scipy.signal.dstep((Ad, Bd, Cd, Dd, context.period_s), n=k + 1)
    assert step[0][k, 0] == pytest.approx(1.0 - math.exp(-k * context.period_s * omega_c), rel=1e-9)
    assert abs(k * context.period_s * omega_c - 1.0) < 0.05


@pytest.mark.parametrize("agent", ["agent1", "agent3"])
def test_a_constant_input_disturbance_is_cancelled_and_the_output_follows_the_reference_model(contexts, agent):
    """gamma = 1e5 (the top of the tunables' range; omega_a T <= 0.41). Not the bare cart (agent 2):
    the predictor's matrix is A_f (A_m = A_f, Hovakimyan and Cao Sec. 2.2), whose slowest pole is
    -0.45 rad/s, and the adaptive law sees xi~ only through P Bbar; for the bare cart
    |A_f^-1 Bbar| = 1/K2 = 0.007 (0.05 and 0.08 for the pendulum carts), so the part of
    theta_hat^T sigma - d0 left after the fast phase leaves with A_f's slow mode: 16 % at 0.1 s,
    7 % at 3 s, 1 % at 6 s at gamma = 1e5 (50 % at 3 s at the default 1e4). That is the
    architecture's, not a defect of the law: the reference model's slow mode is the thesis'."""
    context = alone(contexts[agent])
    d0, y0, steps = 1.0, 0.05, 3000
    run = simulate(context, made(context, adaptation_gain=1e5), steps, disturbance=lambda x: d0, y0=y0)
    last = slice(steps - 500, steps)
    assert np.abs(run["u_ad"][last] + d0).max() < 0.01 * d0  # u_ad -> -d0
    error = np.abs(run["y"] - run["y_r"])
    assert error[last].max() < 2e-4  # y -> y_r (m), while the reference still moves
    assert np.abs(run["y_r"][last] - run["y_r"][0]).max() > 0.01
    assert np.abs(run["z"][last] - run["z_r"][last]).max() < 2e-4
    # the nominal law alone: the same disturbance kept in its integrator, y off the reference model
    _, y_nominal = nominal_run(context, steps, disturbance=lambda x: d0, y0=y0)
    assert np.abs(y_nominal[last] - run["y_r"][last]).max() > 10 * error[last].max()


def test_the_projection_keeps_theta_hat_within_its_bound(contexts):
    """A 5 V disturbance, theta_max = 0.5 w_max = 1 V: ||theta_hat|| <= theta_max at every period
    and it reaches the bound (the adaptation pushes outwards all the time)."""
    context = alone(contexts["agent2"])
    law = made(context, adaptation_gain=1e5, theta_max_scale=0.5)
    theta_max = 0.5 * context.w_max
    run = simulate(context, law, 800, disturbance=lambda x: 5.0)
    norms = np.linalg.norm(run["theta"], axis=1)
    assert norms.max() <= theta_max * (1.0 + 1e-12)
    assert norms[-100:].min() > 0.99 * theta_max
    assert law.agent.W_max == theta_max


def test_adaptation_off_is_the_nominal_law_and_the_switch_starts_the_predictor_at_xi(contexts):
    context = alone(contexts["agent3"], mode="switch", switch_time_s=0.5)
    steps, d0 = 1000, 0.8
    run = simulate(context, made(context), steps, disturbance=lambda x: d0, y0=0.03)
    u_nominal, _ = nominal_run(context, 500, disturbance=lambda x: d0, y0=0.03)
    assert np.array_equal(run["u"][:500], u_nominal) or np.abs(run["u"][:500] - u_nominal).max() < 1e-12
    assert not run["theta"][:500].any() and not run["u_ad"][:500].any()
    assert np.abs(run["u_ad"][-1] + d0) < 0.1 * d0  # on from 0.5 s: u_ad takes the disturbance over


def _l1_norm_scipy(context, omega_c):
    """max_i int |g_i| of G(s) = (sI - A_f)^-1 Bbar (1 - C(s)) from scipy.signal.impulse.

    One impulse response with every state an output (C = [I 0]), then the trapezoid rule on
    each output g_i (column i, shape (300001,), 60 s at 0.2 ms): the same numbers as one
    response per output row, bit for bit (measured), in a fifth of the time."""
    A_f, Bbar, _ = matrices(context)
    q = A_f.shape[0]
    A_G = np.block([[A_f, -Bbar], [np.zeros((1, q)), np.array([[-omega_c]])]])
    B_G = np.vstack([Bbar, [[omega_c]]])
    t = np.linspace(0.0, 60.0, 300001)
    _, g = scipy.signal.impulse((A_G, B_G, np.eye(q, q + 1), np.zeros((q, 1))), T=t)
    trapezoid = np.trapezoid if hasattr(np, "trapezoid") else np.trapz
    return max(trapezoid(np.abs(g[:, i]), t) for i in range(q))


@pytest.mark.parametrize("agent", ["agent1", "agent2", "agent3"])
def test_the_l1_norm_condition_refuses_exactly_the_settings_that_violate_it(contexts, agent):
    context = alone(contexts[agent])
    n = context.n_states
    oracle = {}  # scipy's ||G||_L1 per bandwidth: two of the settings share 25 Hz
    for f_c, scale in ((5.0, 1.0), (25.0, 1.0), (25.0, 2.0), (60.0, 2.0)):
        omega_c = 2.0 * math.pi * f_c
        if f_c not in oracle:
            oracle[f_c] = _l1_norm_scipy(context, omega_c)
        g = oracle[f_c]
        lam = g * math.sqrt(n) * scale * context.w_max
        assert abs(lam - 1.0) > 0.03, (agent, f_c, scale, lam)  # no borderline case
        kept = made(context, filter_bandwidth_hz=f_c, theta_max_scale=scale, enforce_l1_condition=False)
        assert kept.g_l1_norm == pytest.approx(g, rel=5e-3)
        assert kept.l1_condition == pytest.approx(lam, rel=5e-3)
        if lam < 1.0:
            made(context, filter_bandwidth_hz=f_c, theta_max_scale=scale)
        else:
            with pytest.raises(LawError, match=r"L1-norm condition.*filter_bandwidth_hz = .*theta_max_scale"):
                made(context, filter_bandwidth_hz=f_c, theta_max_scale=scale)
    # the defaults pass on every agent of the paper scenario
    assert made(context).l1_condition < 1.0


@pytest.mark.parametrize("settings, name", [
    ({"adaptation_gain": 0.0}, "adaptation_gain"), ({"adaptation_gain": -1e3}, "adaptation_gain"),
    ({"adaptation_gain": float("nan")}, "adaptation_gain"), ({"adaptation_gain": True}, "adaptation_gain"),
    ({"filter_bandwidth_hz": 0.0}, "filter_bandwidth_hz"), ({"filter_bandwidth_hz": "10"}, "filter_bandwidth_hz"),
    ({"theta_max_scale": -1.0}, "theta_max_scale"), ({"theta_max_scale": float("inf")}, "theta_max_scale"),
    ({"enforce_l1_condition": "yes"}, "enforce_l1_condition"),
])
def test_bad_settings_are_refused_with_the_setting_named(settings, name):
    with pytest.raises(ValueError, match=name):
        L1AdaptiveLaw(**settings)
    with pytest.raises(LawError, match=name):
        instantiate(get_law("l1_adaptive"), settings)


def test_a_filter_above_the_nyquist_frequency_is_refused_at_setup(contexts):
    with pytest.raises(LawError, match="filter_bandwidth_hz = 600 Hz must be below the Nyquist frequency 500 Hz"):
        made(alone(contexts["agent1"]), filter_bandwidth_hz=600.0, enforce_l1_condition=False)
