"""One adaptive update (eq. 2.20) of the reference law and of the compiled kernel against the
closed form, at the dispatcher's level (the code a run executes).

Why: the Sec. 2.6 claims cannot see a missing projection, because the hard rescale after the
update keeps ||What|| <= W_max whatever the projection does, and they pass with the adaptation
gain halved. Here one control tick is driven from chosen states and compared with what the
thesis' equations give, written out below independently of mjbench.control.projection:

* Y = Gamma_W sigma(x) (xi~^T P Bbar), sigma(x) = [1, x], xi~ = [x - x_r; z - z_r], with
  Gamma_W the literal diagonal of thesis Table 2.4 (not the package's copy of it);
* eq. 2.1, f(W) = ((1 + eps) W^T W - W_max^2) / (eps W_max^2), grad f = 2 (1 + eps) W / (eps W_max^2),
  Proj(W, Y) = Y - f (grad f^T Y) / (grad f^T Gamma grad f) Gamma grad f  if f > 0 and grad f^T Y > 0,
  else Y;
* one forward-Euler step over the period T (dt ||Y|| is kept at eps W_max / 20, far below the
  boundary layer's thickness, where the law takes a single step: docs/controller.md), then the
  guard: W scaled back to W_max if longer.

P and Bbar (A_f^T P + P A_f = -I, tested in tests/test_control_math.py) are taken from the
design, the measured state comes from the plant with ideal sensors, and the test checks that
the tick saw exactly that state.
"""

from pathlib import Path

import numpy as np
import pytest

from mjbench.control.network_setup import make_agents
from mjbench.scenario.parts import communication_graph, gain_settings, plant_parts
from mjbench.platform.builder import build_plant
from mjbench.scenario import load_scenario
from mjbench.sim.dispatcher import AdaptationSchedule, NetworkDispatcher
from fast_path import fast_path_or_skip

REPO = Path(__file__).resolve().parents[1]

# thesis Table 2.4: the diagonal of Gamma_W, bias first (agent 1 the long pendulum, agent 3 the medium)
TABLE_2_4_GAMMA_W = {
    "agent1": (420.0, 350.0, 350.0, 350.0, 350.0),
    "agent3": (448.0, 336.0, 224.0, 168.0, 28.0),
}
W_MAX, EPS = 2.0, 0.01  # Table 2.4
# each agent's measured state [x (m), theta (rad), xdot (m/s), thetadot (rad/s)] at the tick
STATES = {"agent1": (0.003, 0.002, 0.01, -0.02), "agent3": (-0.004, 0.0015, -0.012, 0.03)}
STEP_FRACTION = 0.05  # dt ||Y|| = 0.05 eps W_max = 0.001: one Euler step
IMPLEMENTATIONS = ["reference", "fast"]


def closed_form_proj(W, Y, gamma_diag, w_max, eps):
    """Proj(W, Y) of thesis eq. 2.1, written out."""
    f = ((1.0 + eps) * (W @ W) - w_max**2) / (eps * w_max**2)
    grad = 2.0 * (1.0 + eps) * W / (eps * w_max**2)
    if f <= 0.0 or grad @ Y <= 0.0:
        return Y.copy()
    G_grad = gamma_diag * grad
    return Y - f * (grad @ Y) / (grad @ G_grad) * G_grad


def guard(W, w_max):
    norm = np.linalg.norm(W)
    return W * (w_max / norm) if norm > w_max else W


def _network(implementation):
    scenario = load_scenario(REPO / "scenarios" / "paper.yaml", ["adaptation.mode=on", "sensors.ideal=true"])
    if implementation == "fast":
        cls = fast_path_or_skip("the compiled controller needs a C compiler").FastNetworkDispatcher
    else:
        cls = NetworkDispatcher
    plant = build_plant(plant_parts(scenario))
    schedule = AdaptationSchedule(scenario.adaptation.mode, scenario.adaptation.switch_time_s)
    dispatcher = cls(scenario, plant, communication_graph(scenario), make_agents(plant_parts(scenario), gain_settings(scenario)), schedule)
    data = plant.make_data()
    dispatcher.start(data)
    return scenario, plant, dispatcher, data


def _law_state(law):
    """The object holding an agent's x_r, z_r, z, What: the reference law's DistributedAdaptiveAgent,
    or the kernel's state view."""
    return getattr(law, "agent", law)


def _drive_one_tick(implementation, z_of, W_of):
    """One control tick at t = 0 from x_r = 0, z_r = 0, z = z_of(name), What = W_of(name) and the
    plant at STATES; returns {name: (What after, e_PB, Y, What before)} for the pendulum agents."""
    scenario, plant, dispatcher, data = _network(implementation)
    design = make_agents(plant_parts(scenario), gain_settings(scenario))
    names = list(dispatcher.names)
    carts = {cart.name: cart for cart in plant.carts}
    setup = {}
    for name, x in STATES.items():
        cart = carts[name]
        data.qpos[cart.slide_qpos], data.qpos[cart.hinge_qpos] = x[0], x[1]
        data.qvel[cart.slide_dof], data.qvel[cart.hinge_dof] = x[2], x[3]
        agent = design[name]
        PB = agent.P @ agent.Bbar[:, 0]
        z = z_of(name, np.asarray(x), PB)
        xi = np.concatenate([x, [z]])  # x_r = 0, z_r = 0
        e_PB = float(xi @ PB)
        sigma = np.concatenate([[1.0], x])
        Y = np.asarray(TABLE_2_4_GAMMA_W[name]) * sigma * e_PB
        W0 = W_of(name, Y)
        state = _law_state(dispatcher.agents[names.index(name)])
        state.xr = np.zeros(len(x))
        state.zr = 0.0
        state.z = z
        state.W_hat = W0.reshape(-1, 1)
        setup[name] = (e_PB, Y, W0)
    dispatcher(plant.model, data)
    assert dispatcher.last_tick == 0
    out = {}
    for name, (e_PB, Y, W0) in setup.items():
        k = names.index(name)
        measured = np.asarray(dispatcher.latest.measurements[k], dtype=float)
        assert np.array_equal(measured, np.asarray(STATES[name])), (name, measured)  # ideal sensors: the state itself
        W1 = np.asarray(_law_state(dispatcher.agents[k]).W_hat, dtype=float).reshape(-1)
        out[name] = (W1, e_PB, Y, W0)
    return scenario, out


def _z_for_step(name, x, PB):
    """z such that dt ||Y|| = STEP_FRACTION eps W_max, with e_PB > 0 (agent 1) and < 0 (agent 3)."""
    sigma = np.concatenate([[1.0], x])
    dt = 1e-3
    target = STEP_FRACTION * EPS * W_MAX / (dt * np.linalg.norm(np.asarray(TABLE_2_4_GAMMA_W[name]) * sigma))
    if name == "agent3":
        target = -target
    return (target - x @ PB[:-1]) / PB[-1]


def _on_sphere_outward(name, Y):
    """A point on ||W|| = W_max (f = 1) with the update pointing outward (W^T Y > 0), not along a
    principal axis of Gamma_W, so that the projection's correction is visible in W's direction."""
    direction = np.array([1.0, -0.8, 0.6, 0.5, -0.4])
    if direction @ Y < 0:
        direction = -direction
    return W_MAX * direction / np.linalg.norm(direction)


@pytest.mark.parametrize("implementation", IMPLEMENTATIONS)
def test_update_on_the_w_max_sphere_is_the_closed_form_projection(implementation):
    """What on the W_max sphere, the rate pointing outward: the update is the Euler step of the
    projected (tangential) rate, then the guard. Without the projection, with the law's sign
    flipped or with another gain the result differs by far more than round-off (checked)."""
    scenario, out = _drive_one_tick(implementation, _z_for_step, _on_sphere_outward)
    dt = scenario.control.period_s
    for name, (W1, e_PB, Y, W0) in out.items():
        gamma = np.asarray(TABLE_2_4_GAMMA_W[name])
        assert np.linalg.norm(W0) == pytest.approx(W_MAX, rel=1e-15) and W0 @ Y > 0
        assert dt * np.linalg.norm(Y) == pytest.approx(STEP_FRACTION * EPS * W_MAX, rel=1e-9)
        rate = closed_form_proj(W0, Y, gamma, W_MAX, EPS)
        assert abs(W0 @ rate) < 1e-9 * np.linalg.norm(W0) * np.linalg.norm(Y)  # at f = 1 the projected rate is tangential
        expected = guard(W0 + dt * rate, W_MAX)
        # what the mutants of tools/mutation.py would give: the test must tell them apart
        for wrong in (guard(W0 + dt * Y, W_MAX),                                          # no projection
                      guard(W0 + dt * closed_form_proj(W0, -Y, gamma, W_MAX, EPS), W_MAX),  # sign flipped
                      guard(W0 + dt * closed_form_proj(W0, Y / 2, gamma / 2, W_MAX, EPS), W_MAX)):  # gain halved
            assert np.max(np.abs(wrong - expected)) > 1e-6
        assert np.max(np.abs(W1 - expected)) <= 1e-12, (name, W1 - expected)
        assert np.linalg.norm(W1) == pytest.approx(W_MAX, rel=1e-12)


@pytest.mark.parametrize("implementation", IMPLEMENTATIONS)
def test_one_update_inside_the_ball_is_gamma_sigma_error_dt(implementation):
    """From What = 0 (f < 0, no projection) one tick moves What by exactly
    T Gamma_W sigma(x) (xi~^T P Bbar): the step's size is Table 2.4's gain, its sign the thesis'."""
    scenario, out = _drive_one_tick(implementation, _z_for_step, lambda name, Y: np.zeros(5))
    dt = scenario.control.period_s
    for name, (W1, e_PB, Y, W0) in out.items():
        sigma = np.concatenate([[1.0], STATES[name]])
        expected = dt * np.asarray(TABLE_2_4_GAMMA_W[name]) * sigma * e_PB
        assert np.allclose(W1, expected, rtol=1e-12, atol=1e-18), (name, W1 / (dt * sigma * e_PB))
        # the gain, read back per basis function: Table 2.4's diagonal
        assert np.allclose(W1 / (dt * sigma * e_PB), TABLE_2_4_GAMMA_W[name], rtol=1e-12)
