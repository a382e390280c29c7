"""The super-twisting law (mjbench/laws/super_twisting.py) against textbook results, without MuJoCo.

* the scalar super-twisting ODE (integrated here, not with the law's code) converges in finite
  time to Levant's discrete accuracy |s| = O(T^2) when the gains satisfy k2 > L,
  k1^2 >= 4 L (k2 + L) / (k2 - L), and is driven away by a worst-case perturbation
  (rho' = L sign(s)) when k2 < L;
* the law's setup refuses gains outside that region, naming the condition and the bound;
* two steps of the law against the closed form of eq. 3, s computed here from P and Bbar;
* on the agent's nominal model (scipy's exact ZOH) with a bounded-rate input disturbance the
  law slides (s -> 0, xi~ -> 0) where the nominal law does not; without a disturbance it is
  the nominal law.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import scipy.signal

from mjbench.laws.api import Inputs, LawError
from mjbench.laws.build import agent_contexts
from mjbench.laws.super_twisting import SuperTwistingLaw
from mjbench.laws.thesis import FrictionCompensationLaw
from mjbench.scenario import load_scenario

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def contexts():
    return agent_contexts(load_scenario(REPO / "scenarios" / "paper.yaml"))


def sta_ode(k1, k2, rho_rate, dt, seconds, s0=1.0, rho0=0.0):
    """s' = -k1 |s|^(1/2) sgn(s) + v + rho, v' = -k2 sgn(s), rho' = rho_rate(t, s), forward Euler."""
    s, v, rho = s0, 0.0, rho0
    out = []
    for k in range(int(round(seconds / dt))):
        sg = np.sign(s)
        s, v, rho = s + dt * (-k1 * math.sqrt(abs(s)) * sg + v + rho), v - dt * k2 * sg, rho + dt * rho_rate(k * dt, s)
        out.append(s)
    return np.array(out)


def test_the_scalar_super_twisting_converges_to_order_t_squared_inside_the_condition():
    L = 2.0
    k2 = 2.0 * L
    k1 = 1.2 * 2.0 * math.sqrt(L * (k2 + L) / (k2 - L))
    rate = lambda t, s: L * math.cos(3.0 * t)  # noqa: E731  |rho'| <= L
    worst = []
    for dt in (1e-3, 5e-4):
        s = sta_ode(k1, k2, rate, dt, 8.0, rho0=0.5)
        tail = np.abs(s[int(4.0 / dt):])  # after the finite reaching time (~2 s from s0 = 1 here)
        worst.append(tail.max())
    assert worst[0] < 20.0 * 1e-3 ** 2  # |s| <= mu T^2 with a modest mu
    assert worst[0] / worst[1] > 2.5  # and it scales as T^2 (ratio 4 ideally), not as T (ratio 2)


def test_the_scalar_super_twisting_is_driven_away_below_the_condition():
    """The ramp rho = L t (|rho'| = L): w = v + rho has w' = L - k2 sgn(s) >= L - k2 > 0 when
    k2 < L, so w and then s grow without bound whatever k1 is; with k2 > L the same ramp is rejected."""
    L, k1 = 2.0, 10.0
    below = sta_ode(k1, 0.7 * L, lambda t, s: L, 1e-3, 10.0, s0=0.01)
    assert below[-1] > 0.3 and below[-1] > 3.0 * below[len(below) // 2]  # growing as t^2 / k1^2
    above = sta_ode(k1, 1.5 * L, lambda t, s: L, 1e-3, 10.0, s0=0.01)
    assert np.abs(above[-2000:]).max() < 100.0 * 1e-3 ** 2  # Levant's O(T^2) band (mu grows with the gains)


def test_setup_refuses_gains_outside_the_condition_and_accepts_inside(contexts):
    context = contexts["agent1"]
    L = 10.0 / context.force_per_volt_n
    k1_min = 2.0 * math.sqrt(L * (3 * L) / L)  # k2 = 2 L
    with pytest.raises(LawError, match=r"k2 > L.*force_rate_bound_n_per_s.*smallest: k2 >"):
        SuperTwistingLaw(k2=0.9 * L, k1=100.0).setup(context)
    with pytest.raises(LawError, match=rf"smallest: k1 >= {k1_min:.6g}"):
        SuperTwistingLaw(k2=2.0 * L, k1=0.999 * k1_min).setup(context)
    law = SuperTwistingLaw(k2=2.0 * L, k1=1.001 * k1_min)
    law.setup(context)
    assert law.L == pytest.approx(L, rel=1e-15)
    for name in ("agent1", "agent2", "agent3"):  # the parametrized defaults lie inside, for every agent
        law = SuperTwistingLaw(integral_margin=1.2, proportional_margin=1.0)
        law.setup(contexts[name])
        assert law.k2 > law.L and law.k1 ** 2 >= 4 * law.L * (law.k2 + law.L) / (law.k2 - law.L) * (1 - 1e-12)


def test_bad_settings_are_refused_with_the_setting_named():
    for key, value in (("force_rate_bound_n_per_s", 0.0), ("integral_margin", 1.0), ("proportional_margin", 0.9),
                       ("k1", -1.0), ("equivalent_control", "yes")):
        with pytest.raises(ValueError, match=key):
            SuperTwistingLaw(**{key: value})


@pytest.mark.parametrize("equivalent", [True, False])
def test_two_steps_against_the_closed_form_and_the_correction_opposes_s(contexts, equivalent):
    context = contexts["agent1"]
    law = SuperTwistingLaw(equivalent_control=equivalent)
    law.setup(context)
    agent = law.agent
    P, Bbar, A_f = agent.P, agent.Bbar[:, 0], agent.A_f
    b = Bbar @ P @ Bbar
    T = context.period_s
    x1 = np.array([0.002, -0.004, 0.01, -0.03])
    nominal = -float(context.K1[0] @ x1) - float(context.K2[0, 0]) * 0.0
    command = law.step(Inputs(0.0, x1, (), 0.0))
    xi = np.concatenate([x1, [0.0]])  # the reference model is at rest at 0 with mu = 0
    s1 = float(xi @ P @ Bbar) / b
    u_st = -law.k1 * math.sqrt(abs(s1)) * np.sign(s1) - (float((Bbar @ P @ A_f) @ xi) / b if equivalent else 0.0)
    assert law.s == pytest.approx(s1, rel=1e-12)
    assert command.voltage_v == pytest.approx(nominal + u_st, rel=1e-12, abs=1e-12)
    assert law.v == pytest.approx(-T * law.k2 * np.sign(s1), rel=1e-15)
    if not equivalent:
        assert np.sign(law.u_st) == -np.sign(s1) != 0.0
    # the second step: v carries -T k2 sign(s1); the states moved with the reference model
    x2 = x1 * 1.5
    z_before, xr, zr = agent.z, agent.xr.copy(), agent.zr
    command = law.step(Inputs(T, x2, (), 0.0))
    xi2 = np.concatenate([x2 - xr, [z_before - zr]])
    s2 = float(xi2 @ P @ Bbar) / b
    u_st2 = (-law.k1 * math.sqrt(abs(s2)) * np.sign(s2) - T * law.k2 * np.sign(s1)
             - (float((Bbar @ P @ A_f) @ xi2) / b if equivalent else 0.0))
    nominal2 = -float(context.K1[0] @ x2) - float(context.K2[0, 0]) * z_before
    assert command.voltage_v == pytest.approx(nominal2 + u_st2, rel=1e-12, abs=1e-12)


def simulate(context, law, seconds, disturbance, y0=0.05):
    """The law on scipy's exact ZOH of the agent's nominal model, input disturbance d(t) (V)."""
    law.setup(context)
    A, B, C = (np.asarray(m, dtype=float) for m in (context.A, context.B, context.C))
    T = context.period_s
    Ad, Bd, *_ = scipy.signal.cont2discrete((A, B, C, np.zeros((1, 1))), T, method="zoh")
    x = np.zeros(A.shape[0])
    errors, voltages, slides = [], [], []
    for k in range(int(round(seconds / T))):
        t = k * T
        lead = y0 if t >= 0.5 else 0.0
        command = law.step(Inputs(t, x.copy(), () if context.hears_leader else (lead,), lead if context.hears_leader else None))
        errors.append(np.abs(law.agent.xi_tilde(x)).max())
        slides.append(getattr(law, "s", 0.0))
        voltages.append(command.voltage_v)
        x = Ad @ x + Bd[:, 0] * (command.voltage_v + disturbance(t))
    return np.array(errors), np.array(voltages), np.array(slides)


@pytest.mark.parametrize("agent", ["agent1", "agent2"])
def test_it_slides_through_a_bounded_rate_disturbance_the_nominal_law_does_not_reject(contexts, agent):
    d = lambda t: (0.6 + 0.3 * math.sin(2.0 * t)) if t >= 1.0 else 0.0  # noqa: E731  |d'| <= 0.6 V/s < L
    context = contexts[agent]
    # the nominal law itself: FrictionCompensationLaw with no compensation (= Table 2.1, adaptation off)
    nominal_err, _, _ = simulate(context, FrictionCompensationLaw(coulomb_guess_n=0.0), 6.0, d)
    law = SuperTwistingLaw(reference_discretization="sampled_loop")
    err, _, s = simulate(context, law, 6.0, d)
    late = slice(int(3.0 / context.period_s), None)
    assert nominal_err[late].max() > 1e-3  # the nominal law leaves the disturbance in xi~
    assert np.abs(s[late]).max() < 1e-4  # on the sliding set (the jump of d at t = 1 s is not Lipschitz)
    # on s = 0 the deviation decays as V = xi~' P xi~ does (V' = -xi~' Q xi~); the nominal law's does not
    assert err[-1] < 0.1 * nominal_err[-1] and err[-1] < 0.8 * err[late][0]


def test_without_a_disturbance_it_is_the_nominal_law_up_to_its_discrete_chattering(contexts):
    """While xi~ = 0 exactly (before the leader's step) u = u_n bit for bit. After it, round-off wakes
    sign(s) and the discrete algorithm chatters in Levant's band |s| = O(T^2) (here <= 40 T^2), with
    |u_st| ~ k1 |s|^(1/2) <= 0.1 V, averaging to ~0."""
    context = contexts["agent1"]
    T = context.period_s
    _, u_nominal, _ = simulate(context, FrictionCompensationLaw(coulomb_guess_n=0.0, reference_discretization="sampled_loop"),
                               3.0, lambda t: 0.0)
    _, u, s = simulate(context, SuperTwistingLaw(reference_discretization="sampled_loop"), 3.0, lambda t: 0.0)
    step = int(0.5 / T)
    assert np.array_equal(u[:step], u_nominal[:step]) and not s[:step].any()
    assert np.abs(s).max() < 100.0 * T ** 2
    assert np.abs(u - u_nominal).max() < 0.1 and np.abs(u_nominal).max() > 0.1


def test_every_draw_of_the_tunable_ranges_lies_inside_the_condition(contexts):
    """The tunables' box (bound [1, 100] N/s, alpha [1.2, 10], beta [1, 5], log-uniform) sets up for every
    agent, corners included: k2 = alpha L > L and k1 = beta k1_min(k2) meets k1^2 >= 4 L (k2 + L) / (k2 - L)
    as the setup check computes it (beta = 1 once failed there by one ulp: 2 sqrt(x) squared < 4 x), and
    with margin in exact arithmetic (k1^2 / bound = beta^2 to 1e-12)."""
    ranges = {t.name: (t.low, t.high) for t in SuperTwistingLaw.tunables}
    rng = np.random.default_rng(3)
    names = ("force_rate_bound_n_per_s", "integral_margin", "proportional_margin")
    draws = [dict(zip(names, corner)) for corner in np.array(np.meshgrid(*[ranges[n] for n in names])).T.reshape(-1, 3)]
    draws += [{n: float(np.exp(rng.uniform(*np.log(ranges[n])))) for n in names} for _ in range(200)]
    for name, context in contexts.items():
        for settings in draws:
            law = SuperTwistingLaw(**settings)
            law.setup(context)  # no LawError
            L = settings["force_rate_bound_n_per_s"] / context.force_per_volt_n
            bound = 4.0 * L * (law.k2 + L) / (law.k2 - L)
            assert law.k2 > L and law.k1 * law.k1 >= bound, (name, settings)
            assert law.k2 / L == pytest.approx(settings["integral_margin"], rel=1e-14)
            assert law.k1 ** 2 / bound == pytest.approx(settings["proportional_margin"] ** 2, rel=1e-12)
