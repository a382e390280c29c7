"""The disturbance-observer law (mjbench/laws/dob.py) against closed forms, without MuJoCo.

The plant is the agent's own nominal model sampled exactly by scipy.signal.cont2discrete
(zero-order hold), read without noise, with a constant input disturbance d0 (V) switched on at
a known tick: x[k+1] = Ad x[k] + Bd (u[k] + d[k]). On that plant the observer's model residual
is exactly d, so its estimate must be the sampled step response of Q(s) = g / (s + g):
d_hat(t_on + m T) = d0 (1 - exp(-g m T)), to round-off (1e-9 V: the residual divides a
velocity difference of ~1e-4 m/s by bd_v ~ 2.5e-3 m/s/V, ~1e-14 V per tick, summed over
thousands of ticks)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import scipy.signal

from mjbench.laws.api import Inputs
from mjbench.laws.build import agent_contexts
from mjbench.laws.dob import DisturbanceObserverLaw
from mjbench.scenario import load_scenario

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def contexts():
    return agent_contexts(load_scenario(REPO / "scenarios" / "paper.yaml"))


def simulate(context, law, seconds, d0=0.0, t_on=1.0, y0=0.05, t_step=0.5):
    """Run ``law`` on the exact ZOH of the agent's nominal model; the leader (or the neighbour's
    message) steps to y0 at t_step, the input disturbance d0 (V) is on from t_on. Returns
    (t, x history (K+1, n), d_hat history (K,), u history (K,), law)."""
    law.setup(context)
    A, B, C = (np.asarray(m, dtype=float) for m in (context.A, context.B, context.C))
    T = context.period_s
    Ad, Bd, *_ = scipy.signal.cont2discrete((A, B, C, np.zeros((1, 1))), T, method="zoh")
    x = np.zeros(A.shape[0])
    xs, d_hats, us = [x.copy()], [], []
    steps = int(round(seconds / T))
    k_on = int(round(t_on / T))
    for k in range(steps):
        t = k * T
        y_lead = y0 if t >= t_step else 0.0
        inputs = Inputs(t, x.copy(), () if context.hears_leader else (y_lead,),
                        y_lead if context.hears_leader else None)
        u = law.step(inputs).voltage_v
        d = d0 if k >= k_on else 0.0
        x = Ad @ x + Bd[:, 0] * (u + d)
        xs.append(x.copy())
        d_hats.append(law.d_hat)
        us.append(u)
    return np.arange(steps) * T, np.array(xs), np.array(d_hats), np.array(us), k_on


@pytest.mark.parametrize("agent", ["agent1", "agent2"])
@pytest.mark.parametrize("gain", [0.0, 1.0])
def test_the_estimate_is_the_q_filters_sampled_step_response(contexts, agent, gain):
    f, d0 = 1.5, -0.6
    law = DisturbanceObserverLaw(bandwidth_hz=f, compensation_gain=gain)
    t, _, d_hat, _, k_on = simulate(contexts[agent], law, 4.0, d0=d0)
    g = 2.0 * math.pi * f
    m = np.arange(len(t)) - k_on  # ticks since the disturbance came on
    expected = np.where(m > 0, d0 * (1.0 - np.exp(-g * np.maximum(m, 0) * contexts[agent].period_s)), 0.0)
    assert np.max(np.abs(d_hat - expected)) < 1e-9
    assert abs(d_hat[-1] - d0) < 1e-6  # 2.5 time constants... and more: it converged


@pytest.mark.parametrize("agent", ["agent1", "agent2", "agent3"])
def test_no_disturbance_on_the_nominal_plant_means_no_estimate(contexts, agent):
    law = DisturbanceObserverLaw(bandwidth_hz=3.0)
    _, xs, d_hat, us, _ = simulate(contexts[agent], law, 5.0, d0=0.0)
    assert np.ptp(xs[:, 0]) > 0.03 and np.abs(us).max() > 0.05  # the cart did move on the step
    assert np.abs(d_hat).max() < 1e-11


def test_the_bandwidth_sets_the_time_constant_one_over_g(contexts):
    for f in (0.5, 1.0, 4.0):
        law = DisturbanceObserverLaw(bandwidth_hz=f, compensation_gain=0.0)
        t, _, d_hat, _, k_on = simulate(contexts["agent2"], law, 1.0 + 4.0 / f, d0=1.0)
        # the first tick at which 1 - 1/e is reached, after the switch-on tick
        k63 = int(np.argmax(d_hat >= 1.0 - math.exp(-1.0)))
        tau = (k63 - k_on) * contexts["agent2"].period_s
        assert tau == pytest.approx(1.0 / (2.0 * math.pi * f), abs=contexts["agent2"].period_s)


@pytest.mark.parametrize("agent", ["agent1", "agent2"])
def test_compensation_restores_the_undisturbed_closed_loop(contexts, agent):
    """Integral action alone also brings y back to y0, but with the disturbance absorbed in z (u_n
    must then supply -d0); with the DOB, z and the state return to the undisturbed loop's, and the
    output's excursion from the undisturbed trajectory is less than half."""
    d0, seconds = 0.8, 12.0
    _, nominal, _, _, _ = simulate(contexts[agent], DisturbanceObserverLaw(compensation_gain=0.0), seconds, d0=0.0)
    free_law = DisturbanceObserverLaw(compensation_gain=0.0)
    _, free, _, _, _ = simulate(contexts[agent], free_law, seconds, d0=d0)
    dob_law = DisturbanceObserverLaw(compensation_gain=1.0)
    _, comp, _, _, _ = simulate(contexts[agent], dob_law, seconds, d0=d0)
    nom_law = DisturbanceObserverLaw(compensation_gain=0.0)
    simulate(contexts[agent], nom_law, seconds, d0=0.0)
    # z_ss = z of the undisturbed loop: 12 s after the switch-on the gap is 1e-6 to 2e-5 m s, against
    # 6e-3 to 4e-2 m s without compensation (where z must hold u_n = -d0 in steady state)
    gap_dob, gap_free = abs(dob_law.agent.z - nom_law.agent.z), abs(free_law.agent.z - nom_law.agent.z)
    assert gap_free > 5e-3 and gap_dob < 1e-3 * gap_free
    assert np.abs(comp[-1] - nominal[-1]).max() < 0.1 * np.abs(free[-1] - nominal[-1]).max()
    assert dob_law.u_dob == pytest.approx(-d0, abs=1e-9)
    excursion = lambda xs: np.max(np.abs(xs[:, 0] - nominal[:, 0]))  # noqa: E731
    assert excursion(comp) < 0.5 * excursion(free)


def test_the_compensation_bound_and_the_commanded_voltage_clip(contexts):
    law = DisturbanceObserverLaw(bandwidth_hz=2.0, max_compensation_v=0.3)
    simulate(contexts["agent2"], law, 4.0, d0=2.0)
    assert law.d_hat > 1.5 and law.u_dob == -0.3


def test_bad_settings_are_refused_with_the_setting_named():
    for key, value in (("bandwidth_hz", 0.0), ("bandwidth_hz", math.inf), ("compensation_gain", math.nan),
                       ("max_compensation_v", -1.0), ("max_compensation_v", True)):
        with pytest.raises(ValueError, match=key):
            DisturbanceObserverLaw(**{key: value})
