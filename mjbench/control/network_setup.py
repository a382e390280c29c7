"""Design every agent's controller: per-agent design models and gains, and the design checks.

The agents are designed on the *nominal* model (eq. 2.22-2.24) computed from the plant's
physical parameters (:class:`~mjbench.platform.parts.PlantParts`), never on the MuJoCo plant.
Gains (:class:`~mjbench.control.parts.GainSettings`): Table 2.4 by pendulum kind
(``source: thesis``), per-agent overrides, or an LQR design (``source: lqr``) for carts without
thesis gains. A scenario resolves into both parts once (:func:`mjbench.scenario.parts.resolve`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mjbench.control.agent_law import DistributedAdaptiveAgent
from mjbench.control.design import AgentDesign, NetworkDesignReport, check_network, lqr_gains
from mjbench.control.gains import AgentGains, TABLE_2_4
from mjbench.control.graph import CommunicationGraph
from mjbench.control.parts import GainSettings
from mjbench.errors import MjbenchInputError
from mjbench.platform.design_model import DesignModel, design_model
from mjbench.platform.parts import CartParts, PlantParts


@dataclass(frozen=True)
class AgentSetup:
    """Everything one agent's controller is built from."""

    name: str
    model: DesignModel
    gains: AgentGains


def agent_setups(plant: PlantParts, gains: GainSettings) -> dict[str, AgentSetup]:
    """Design model (eq. 2.22-2.24) and gains for every agent, in cart order."""
    setups = {}
    for cart in plant.carts:
        model = design_model(cart.cart, plant.motor, cart.pendulum, plant.gravity_m_s2)
        setups[cart.name] = AgentSetup(cart.name, model, _gains_for(gains, cart, model))
    return setups


def _gains_for(config: GainSettings, cart: CartParts, model: DesignModel) -> AgentGains:
    kind = cart.pendulum_kind
    n = model.n_states
    override = config.overrides.get(cart.name)
    if override is not None:
        if len(override.K1) != n or len(override.gamma_w) != n + 1:
            raise MjbenchInputError(
                f"controller.agents.{cart.name}: K1 needs {n} entries and gamma_w {n + 1} "
                f"(states {list(model.state_names)}, basis [1, {', '.join(model.state_names)}]); "
                f"got {len(override.K1)} and {len(override.gamma_w)}"
            )
        return AgentGains(kind, tuple(override.K1), override.K2, tuple(override.gamma_w), config.w_max, config.projection_epsilon)
    if config.source == "thesis" and kind in TABLE_2_4:
        row = TABLE_2_4[kind]
        return AgentGains(kind, row.k1_row, row.k2, row.gamma_w_diagonal, config.w_max, config.projection_epsilon)
    if config.source == "thesis":
        raise MjbenchInputError(
            f"controller: cart {cart.name!r} has a custom pendulum, which Table 2.4 has no gains for; "
            f"set controller.gains: lqr or give controller.agents.{cart.name}"
        )
    weights = config.lqr_state_weight or (1.0,) * n
    if len(weights) != n:
        raise MjbenchInputError(f"controller.lqr_state_weight needs {n} entries for cart {cart.name!r}, got {len(weights)}")
    Q = np.diag(list(weights) + [config.lqr_integrator_weight])
    K1, K2 = lqr_gains(model.A, model.B, model.C, Q, np.array([[config.lqr_input_weight]]))
    return AgentGains(
        kind,
        tuple(float(k) for k in K1.ravel()),
        float(K2.ravel()[0]),
        (config.default_gamma_w,) * (n + 1),
        config.w_max,
        config.projection_epsilon,
    )


def design_report(graph: CommunicationGraph, plant: PlantParts, gains: GainSettings) -> NetworkDesignReport:
    """The design checks: A_fi Hurwitz, gamma_i, rho(FA), (2.15), Assumptions 4-7."""
    setups = agent_setups(plant, gains)
    designs = {
        name: AgentDesign(s.model.A, s.model.B, s.model.C, s.gains.K1, s.gains.K2) for name, s in setups.items()
    }
    q = gains.lyapunov_q_scale
    Q = {name: q * np.eye(s.model.n_states + 1) for name, s in setups.items()}
    return check_network(graph, designs, Q)


def make_agents(plant: PlantParts, gains: GainSettings) -> dict[str, DistributedAdaptiveAgent]:
    """One Table 2.1 controller per agent, designed on the nominal model (P from Q = q I)."""
    agents = {}
    q = gains.lyapunov_q_scale
    for name, setup in agent_setups(plant, gains).items():
        g = setup.gains
        agents[name] = DistributedAdaptiveAgent.from_design(
            setup.model.A,
            setup.model.B,
            setup.model.C,
            g.K1,
            g.K2,
            g.Gamma_W,
            g.w_max,
            g.eps,
            Q=q * np.eye(setup.model.n_states + 1),
        )
    return agents
