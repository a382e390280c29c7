"""The baseline laws against closed forms and textbook properties, without MuJoCo.

Each law is stepped through its public contract (setup(context), step(inputs)) on the nominal
design models of the paper scenario, discretized exactly (zero-order hold at T), so the
checks are independent of the simulator.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg

from mjbench.laws import Command, Inputs
from mjbench.laws.build import agent_contexts, make_laws
from mjbench.laws.centralized import bryson_state_weights, centralized_lqr_gain, stacked_discrete_model, stacked_weights
from mjbench.laws.thesis import EModificationLaw, FrictionCompensationLaw, SigmaModificationLaw, ThesisLaw
from mjbench.scenario import load_scenario

REPO = Path(__file__).resolve().parents[1]


def paper(*overrides):
    return load_scenario(REPO / "scenarios" / "paper.yaml", list(overrides))


def zoh(A, B, T):
    n = A.shape[0]
    M = np.zeros((n + 1, n + 1))
    M[:n, :n], M[:n, n:] = A, B
    E = scipy.linalg.expm(M * T)
    return E[:n, :n], E[:n, n:]


def simulate_network(laws: dict, contexts: dict, y0: float, seconds: float, graph_order):
    """The nominal plants x+ = Ad x + Bd u with the laws in the loop, messages one period late."""
    T = next(iter(contexts.values())).period_s
    plants = {n: zoh(np.asarray(c.A), np.asarray(c.B), T) for n, c in contexts.items()}
    x = {n: np.zeros(c.n_states) for n, c in contexts.items()}
    messages = {n: laws[n].initial_message() for n in graph_order}
    history = []
    for k in range(int(round(seconds / T))):
        t = k * T
        outgoing = {}
        everyone = tuple(x[n].copy() for n in graph_order)
        for n in graph_order:
            c = contexts[n]
            inputs = Inputs(t, x[n].copy(), tuple(messages[j] for j in c.in_neighbours),
                            y0 if c.hears_leader else None, everyone if c.all_agents else None)
            command = laws[n].step(inputs)
            Ad, Bd = plants[n]
            x[n] = Ad @ x[n] + Bd[:, 0] * command.voltage_v
            outgoing[n] = command.message
        messages = outgoing
        history.append({n: float(contexts[n].C[0] @ x[n]) for n in graph_order})
    return history


# --- sigma- and e-modification: the leak integrated exactly ----------------------------


def _one_agent(law, scenario=None):
    scenario = scenario or paper("adaptation.mode=on")
    context = agent_contexts(scenario)["agent1"]
    law.setup(context)
    return law, context


def test_sigma_mod_with_zero_error_decays_the_weights_exactly_as_exp_minus_sigma_gamma_t():
    law, context = _one_agent(SigmaModificationLaw(sigma=0.05))
    W0 = np.array([0.3, -0.2, 0.5, 0.1, -0.4])
    law.agent.reset(W_hat=W0)
    x = np.zeros(4)  # x = x_r = 0, z = z_r = 0: xi~ = 0, so the gradient term is zero
    steps = 500
    for k in range(steps):
        law.step(Inputs(k * context.period_s, x, (), 0.0))
    gamma = np.diag(context.Gamma_W)
    expected = np.exp(-0.05 * gamma * steps * context.period_s) * W0
    assert np.allclose(law.agent.W_hat[:, 0], expected, rtol=1e-12, atol=0.0)
    assert np.all(np.abs(law.agent.W_hat[:, 0]) < np.abs(W0))  # the leak acts


def test_e_mod_with_zero_error_keeps_the_weights_the_leak_scales_with_the_error():
    law, context = _one_agent(EModificationLaw(sigma=1.0))
    W0 = np.array([0.3, -0.2, 0.5, 0.1, -0.4])
    law.agent.reset(W_hat=W0)
    for k in range(200):
        law.step(Inputs(k * context.period_s, np.zeros(4), (), 0.0))
    assert np.array_equal(law.agent.W_hat[:, 0], W0)


@pytest.mark.parametrize("sign", [1.0, -1.0], ids=["e_PB>0", "e_PB<0"])
@pytest.mark.parametrize("cls,sigma", [(SigmaModificationLaw, 0.05), (EModificationLaw, 1.0)])
def test_leaky_weight_step_matches_an_ode_solver_for_the_held_rate(cls, sigma, sign):
    """Both signs of xi~^T P Bbar: e-modification's leak is sigma_e |xi~^T P Bbar| Gamma_jj, a
    decay either way (a law that dropped the absolute value would grow the weights for e_PB < 0)."""
    law, context = _one_agent(cls(sigma=sigma))
    agent = law.agent
    W0 = np.array([0.3, -0.2, 0.5, 0.1, -0.4])
    agent.reset(W_hat=W0)
    x = sign * np.array([0.004, 0.01, -0.02, 0.05])  # an error xi~ != 0 (x_r = 0: xi~ is linear in x)
    Y = agent.weight_update_input(x)[:, 0]
    e_PB = float(agent.xi_tilde(x) @ agent.P @ agent.Bbar[:, 0])
    assert np.sign(e_PB) == sign
    gamma = np.diag(agent.Gamma)
    leak = sigma * gamma * (1.0 if cls is SigmaModificationLaw else abs(e_PB))
    T = context.period_s
    solution = scipy.integrate.solve_ivp(lambda t, w: Y - leak * w, (0.0, T), W0, rtol=1e-12, atol=1e-14)
    law.step(Inputs(0.0, x, (), 0.0))
    assert np.allclose(agent.W_hat[:, 0], solution.y[:, -1], rtol=1e-9, atol=1e-13)


def test_sigma_mod_weights_settle_at_the_leak_equilibrium_under_a_held_gradient():
    law, context = _one_agent(SigmaModificationLaw(sigma=0.05))
    agent = law.agent
    x = np.array([0.004, 0.01, -0.02, 0.05])
    Y = agent.weight_update_input(x)[:, 0]
    leak = 0.05 * np.diag(agent.Gamma)
    for _ in range(3000):  # 3 s >> the slowest leak time constant 1 / (0.05 * 350) = 0.06 s
        agent._advance_weights(context.period_s, Y.reshape(-1, 1))
    assert np.allclose(agent.W_hat[:, 0], Y / leak, rtol=1e-9)


def test_the_robust_laws_drop_the_projection_bound():
    """Projection keeps ||W|| <= W_max; sigma-mod's bound is its equilibrium, here beyond W_max."""
    law, context = _one_agent(SigmaModificationLaw(sigma=1e-4))
    agent = law.agent
    x = np.array([0.004, 0.01, -0.02, 0.05])
    Y = agent.weight_update_input(x)
    for _ in range(2000):
        agent._advance_weights(context.period_s, Y)
    thesis, _ = _one_agent(ThesisLaw())
    for _ in range(2000):
        thesis.agent._advance_weights(context.period_s, thesis.agent.weight_update_input(x))
    assert np.linalg.norm(agent.W_hat) > context.w_max
    assert np.linalg.norm(thesis.agent.W_hat) <= context.w_max * (1 + 1e-12)


# --- friction compensation -----------------------------------------------------------


def test_friction_compensation_adds_the_coulomb_force_in_the_direction_of_motion():
    scenario = paper("adaptation.mode=on")
    context = agent_contexts(scenario)["agent2"]  # the bare cart: x = [x, xdot]
    nominal, comp = ThesisLaw(), FrictionCompensationLaw(coulomb_guess_n=1.3, smoothing_velocity_m_s=0.01)
    nominal.setup(context)
    comp.setup(context)
    for v in (0.5, -0.5, 0.002, 0.0):
        x = np.array([0.01, v])
        inputs = Inputs(20.0, x, (0.0,), None)
        nominal_law = ThesisLaw()
        nominal_law.setup(context)
        comp_law = FrictionCompensationLaw(coulomb_guess_n=1.3, smoothing_velocity_m_s=0.01)
        comp_law.setup(context)
        u_nominal = nominal_law.agent.control(x, (0.0,), None, context.in_weights, 0, False)
        u = comp_law.step(inputs).voltage_v
        force = (u - u_nominal) * context.force_per_volt_n
        assert force == pytest.approx(1.3 * math.tanh(v / 0.01), rel=1e-12, abs=1e-15)
    # far beyond v_s the compensator is the Coulomb force itself, with the motion's sign
    assert 1.3 * math.tanh(0.5 / 0.01) == pytest.approx(1.3, rel=1e-15)


def test_friction_compensation_force_per_volt_is_the_design_models_input_gain():
    context = agent_contexts(paper())["agent2"]
    A, B = np.asarray(context.A), np.asarray(context.B)
    # bare cart: xddot = -B_e/J_eq xdot + (b_u/J_eq) u, so b_u = B[1] J_eq (J_eq from the motor and cart)
    motor = paper().platform.motor.parameters()
    cart = paper().platform.carts[1].cart_parameters()
    J_eq = cart.mass_kg + motor.reflected_inertia_kg
    assert context.force_per_volt_n == pytest.approx(float(B[1, 0]) * J_eq, rel=1e-12)
    assert A.shape == (2, 2)


# --- consensus -----------------------------------------------------------------------


def test_consensus_network_on_the_nominal_plants_converges_to_the_leader():
    scenario = paper()
    contexts = agent_contexts(scenario)
    laws = make_laws(scenario, "consensus")
    order = list(contexts)
    history = simulate_network(laws, contexts, 0.1, 40.0, order)
    final = history[-1]
    for name in order:
        assert final[name] == pytest.approx(0.1, abs=1e-6), name
    # the last agent is still off early on: the chain propagates the target one hop at a time
    assert abs(history[int(0.5 / 0.001)]["agent3"] - 0.1) > 1e-3


def test_consensus_broadcasts_its_measured_output_and_tracks_the_neighbour_average():
    scenario = paper()
    law = make_laws(scenario, "consensus")["agent2"]
    x = np.array([0.03, -0.1])
    command = law.step(Inputs(1.0, x, (0.07,), None))
    assert command.message == 0.03
    assert command.reference_m == 0.07
    K1 = np.asarray(law.context.K1)[0]
    assert command.voltage_v == pytest.approx(-(K1[0] * (0.03 - 0.07) + K1[1] * -0.1), rel=1e-12)


# --- centralized LQR -----------------------------------------------------------------


def _augmented_single_agent_gain(A, B, C, T, q_x, q_z, r):
    Ad, Bd = zoh(A, B, T)
    n = A.shape[0]
    Phi = np.block([[Ad, np.zeros((n, 1))], [T * C, np.ones((1, 1))]])
    Gam = np.vstack([Bd, [[0.0]]])
    Q = np.diag(list(q_x) + [q_z])
    S = scipy.linalg.solve_discrete_are(Phi, Gam, Q, np.array([[r]]))
    return np.linalg.solve(r + Gam.T @ S @ Gam, Gam.T @ S @ Phi)


def test_centralized_lqr_without_formation_cost_is_the_per_agent_lqr():
    contexts = agent_contexts(paper(), information="global")
    first = next(iter(contexts.values()))
    models = first.all_models
    T = 0.001
    limits = {"max_position_m": 0.03, "max_angle_rad": 0.02, "max_velocity_m_s": 0.3, "max_angular_rate_rad_s": 1.0}
    state_weights = bryson_state_weights(first.all_state_names, limits)
    Q = stacked_weights(models, state_weights, 100.0, 0.0)
    K = centralized_lqr_gain(models, T, Q, np.eye(3))
    ns = [np.asarray(A).shape[0] for A, _, _ in models]
    n_total = sum(ns)
    offset = 0
    for i, ((A, B, C), n) in enumerate(zip(models, ns)):
        k = _augmented_single_agent_gain(np.asarray(A), np.asarray(B), np.asarray(C), T, state_weights[i], 100.0, 1.0)[0]
        row = K[i]
        assert np.allclose(row[offset : offset + n], k[:n], rtol=1e-6, atol=1e-9)
        assert row[n_total + i] == pytest.approx(k[n], rel=1e-6)
        others = np.delete(row, list(range(offset, offset + n)) + [n_total + i])
        assert np.max(np.abs(others)) < 1e-6 * np.max(np.abs(row))
        offset += n
    coupled = centralized_lqr_gain(models, T, stacked_weights(models, state_weights, 100.0, 1e3), np.eye(3))
    assert np.max(np.abs(coupled[0, 4:6])) > 1e-3  # agent 1 now feeds back agent 2's state


def test_bryson_weights_are_one_over_the_squared_limits():
    contexts = agent_contexts(paper(), information="global")
    names = next(iter(contexts.values())).all_state_names
    assert names == (("x", "theta", "xdot", "thetadot"), ("x", "xdot"), ("x", "theta", "xdot", "thetadot"))
    limits = {"max_position_m": 0.03, "max_angle_rad": 0.02, "max_velocity_m_s": 0.3, "max_angular_rate_rad_s": 1.0}
    w = bryson_state_weights(names, limits)
    assert np.allclose(w[1], [1 / 0.03**2, 1 / 0.3**2]) and np.allclose(w[0], [1 / 0.03**2, 1 / 0.02**2, 1 / 0.3**2, 1.0])


def test_centralized_lqr_closed_loop_is_stable_and_tracks_the_leader():
    scenario = paper()
    contexts = agent_contexts(scenario, information="global")
    models = next(iter(contexts.values())).all_models
    Phi, Gam = stacked_discrete_model(models, 0.001)
    laws = make_laws(scenario, "lqr_centralized")
    K = np.vstack([laws[name].row for name in contexts])
    assert max(abs(np.linalg.eigvals(Phi - Gam @ K))) < 1.0
    assert all(c.hears_leader for c in contexts.values())
    history = simulate_network(laws, contexts, 0.1, 40.0, list(contexts))
    for name, y in history[-1].items():
        assert y == pytest.approx(0.1, abs=1e-5), name


def test_a_distributed_law_gets_no_global_view():
    contexts = agent_contexts(paper())
    assert all(c.all_agents == () and c.all_models == () for c in contexts.values())
    assert [c.hears_leader for c in contexts.values()] == [True, False, False]
    assert contexts["agent3"].in_neighbours == ("agent2",)
    with pytest.raises(ValueError):
        contexts["agent1"].A[0, 0] = 1.0  # read-only: a law cannot change what it was given


def test_thesis_law_returns_its_reference_at_the_start_of_the_period_and_broadcasts_the_next():
    law = make_laws(paper("adaptation.mode=on"), "thesis")["agent1"]
    y_ref_before = law.agent.y_ref
    command = law.step(Inputs(0.0, np.zeros(4), (), 0.1))
    assert isinstance(command, Command)
    assert command.reference_m == y_ref_before
    assert command.message == law.agent.y_ref != y_ref_before
