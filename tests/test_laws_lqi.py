"""The distributed LQI law against independent computations (no MuJoCo in the loop).

The gains come from mjbench.laws.lqi through mjbench.laws.centralized's ZOH; here the
augmented model is rebuilt with scipy.signal.cont2discrete, the gains checked to be the optimum
(any perturbation raises the quadratic cost computed from a discrete Lyapunov equation), and the
network of nominal plants is run with the law in the loop."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import scipy.linalg
import scipy.signal

from mjbench.laws.build import agent_contexts
from mjbench.laws.api import Inputs
from mjbench.laws.lqi import DistributedLQILaw
from mjbench.scenario import load_scenario

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def contexts():
    return agent_contexts(load_scenario(REPO / "scenarios" / "paper.yaml"))


def augmented(context):
    """F, G of [x; z]+ with z+ = z + T (y - r), from scipy.signal's zero-order hold."""
    A, B, C = (np.asarray(m, dtype=float) for m in (context.A, context.B, context.C))
    n, T = A.shape[0], context.period_s
    Ad, Bd, *_ = scipy.signal.cont2discrete((A, B, C, np.zeros((1, 1))), T, method="zoh")
    F = np.block([[Ad, np.zeros((n, 1))], [T * C, np.ones((1, 1))]])
    G = np.vstack([Bd, np.zeros((1, 1))])
    return F, G


def weights(context, law):
    names = {"x": "max_position_m", "theta": "max_angle_rad", "xdot": "max_velocity_m_s", "thetadot": "max_angular_rate_rad_s"}
    q = [1.0 / law.limits[names[s]] ** 2 for s in context.state_names] + [1.0 / law.limits["max_integral_m_s"] ** 2]
    return np.diag(q), np.array([[1.0 / law.limits["max_voltage_v"] ** 2]])


def cost(F, G, Q, R, K):
    """trace(P) of the closed loop F - G K: sum of the costs from the unit initial states (inf if unstable)."""
    Acl = F - G @ K[None, :]
    if np.max(np.abs(np.linalg.eigvals(Acl))) >= 1.0:
        return np.inf
    P = scipy.linalg.solve_discrete_lyapunov(Acl.T, Q + K[:, None] @ R @ K[None, :])
    return float(np.trace(P))


@pytest.mark.parametrize("agent", ["agent1", "agent2", "agent3"])
@pytest.mark.parametrize("settings", [{}, {"max_angle_rad": 0.05, "max_voltage_v": 2.0, "max_integral_m_s": 0.05}])
def test_the_gains_are_the_optimum_of_the_agents_own_augmented_model(contexts, agent, settings):
    context = contexts[agent]
    law = DistributedLQILaw(**settings)
    law.setup(context)
    K = np.concatenate([law.K1, [law.K2]])
    F, G = augmented(context)
    Q, R = weights(context, law)
    S = scipy.linalg.solve_discrete_are(F, G, Q, R)
    expected = np.linalg.solve(R + G.T @ S @ G, G.T @ S @ F)[0]
    assert np.allclose(K, expected, rtol=1e-7, atol=1e-9)
    assert law.feedforward == pytest.approx(float(law.K1 @ np.asarray(context.C).reshape(-1)), rel=1e-15)
    best = cost(F, G, Q, R, K)
    assert np.isfinite(best)
    rng = np.random.default_rng(0)
    for _ in range(20):  # the LQR is the minimum: every nearby gain costs more
        perturbed = K * (1.0 + 0.05 * rng.standard_normal(K.size))
        assert cost(F, G, Q, R, perturbed) > best
    assert len(K) == context.n_states + 1  # a bare cart has x and xdot only


def test_the_weights_move_the_gains_the_way_brysons_rule_says(contexts):
    context = contexts["agent1"]
    cheap, dear = DistributedLQILaw(max_voltage_v=4.0), DistributedLQILaw(max_voltage_v=0.25)
    cheap.setup(context)
    dear.setup(context)
    # a larger acceptable voltage is cheaper control: larger gains throughout
    assert abs(cheap.K2) > abs(dear.K2) and np.linalg.norm(cheap.K1) > np.linalg.norm(dear.K1)


def test_the_network_of_nominal_plants_follows_the_leader_and_broadcasts_its_outputs(contexts):
    names = ("agent1", "agent2", "agent3")
    laws = {}
    for name in names:
        laws[name] = DistributedLQILaw()
        laws[name].setup(contexts[name])
    T = contexts["agent1"].period_s
    plants = {}
    for name in names:
        c = contexts[name]
        Ad, Bd, *_ = scipy.signal.cont2discrete((np.asarray(c.A), np.asarray(c.B), np.asarray(c.C), np.zeros((1, 1))), T)
        plants[name] = (Ad, Bd[:, 0], np.asarray(c.C).reshape(-1))
    x = {n: np.zeros(contexts[n].n_states) for n in names}
    messages = {n: laws[n].initial_message() for n in names}
    y0 = 0.05
    for k in range(int(30.0 / T)):
        outgoing = {}
        for n in names:
            c = contexts[n]
            command = laws[n].step(Inputs(k * T, x[n].copy(), tuple(messages[j] for j in c.in_neighbours),
                                          y0 if c.hears_leader else None))
            Ad, Bd, C = plants[n]
            assert command.message == pytest.approx(float(C @ x[n]), abs=1e-15)  # it broadcasts its measured y_i
            x[n] = Ad @ x[n] + Bd * command.voltage_v
            outgoing[n] = command.message
        messages = outgoing
    outputs = [float(plants[n][2] @ x[n]) for n in names]
    assert np.allclose(outputs, y0, atol=2e-4)
    assert all(abs(laws[n].z) < 1e-2 for n in names)


def test_bad_settings_are_refused_with_the_setting_named():
    with pytest.raises(ValueError, match="max_voltage_v"):
        DistributedLQILaw(max_voltage_v=0.0)
    with pytest.raises(ValueError, match="max_angle_rad"):
        DistributedLQILaw(max_angle_rad=True)
