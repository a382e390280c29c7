"""Build the controllers a scenario asks for: graph, per-agent design models and gains, checks.

The agents are designed on the *nominal* model (eq. 2.22-2.24) computed from the scenario's
physical parameters, never on the MuJoCo plant. Gains: Table 2.4 by pendulum kind
(``controller.gains: thesis``), per-agent overrides under ``controller.agents``, or an LQR
design (``controller.gains: lqr``) for carts without thesis gains.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from mjbench.control.agent_law import DistributedAdaptiveAgent
from mjbench.control.design import AgentDesign, NetworkDesignReport, check_network, lqr_gains
from mjbench.control.gains import AgentGains, TABLE_2_4
from mjbench.control.graph import CommunicationGraph, graph_of
from mjbench.errors import MjbenchInputError
from mjbench.platform.design_model import DesignModel, design_model

if TYPE_CHECKING:  # the scenario layer sits above this one (docs/architecture.md)
    from mjbench.scenario.schema import Scenario


@dataclass(frozen=True)
class AgentSetup:
    """Everything one agent's controller is built from."""

    name: str
    model: DesignModel
    gains: AgentGains


def communication_graph(scenario: Scenario) -> CommunicationGraph:
    """The scenario's graph (``graph.preset`` or explicit edges), over the carts in order."""
    names = [c.name for c in scenario.platform.carts]
    try:
        return graph_of(names, scenario.graph)
    except ValueError as error:
        raise MjbenchInputError(f"graph: {error}") from None


def agent_setups(scenario: Scenario) -> dict[str, AgentSetup]:
    """Design model and gains for every agent, in cart order."""
    motor = scenario.platform.motor.parameters()
    setups = {}
    for cart in scenario.platform.carts:
        pendulum = cart.pendulum_parameters()
        model = design_model(cart.cart_parameters(), motor, pendulum, scenario.physics.gravity_m_s2)
        setups[cart.name] = AgentSetup(cart.name, model, _gains_for(scenario, cart, model))
    return setups


def _gains_for(scenario: Scenario, cart, model: DesignModel) -> AgentGains:
    config = scenario.controller
    kind = cart.pendulum if isinstance(cart.pendulum, str) else "custom"
    n = model.n_states
    override = config.agents.get(cart.name)
    if override is not None:
        if len(override.K1) != n or len(override.gamma_w) != n + 1:
            raise MjbenchInputError(
                f"controller.agents.{cart.name}: K1 needs {n} entries and gamma_w {n + 1} "
                f"(states {list(model.state_names)}, basis [1, {', '.join(model.state_names)}]); "
                f"got {len(override.K1)} and {len(override.gamma_w)}"
            )
        return AgentGains(kind, tuple(override.K1), override.K2, tuple(override.gamma_w), config.w_max, config.projection_epsilon)
    if config.gains == "thesis" and kind in TABLE_2_4:
        row = TABLE_2_4[kind]
        return AgentGains(kind, row.k1_row, row.k2, row.gamma_w_diagonal, config.w_max, config.projection_epsilon)
    if config.gains == "thesis":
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


def design_report(scenario: Scenario) -> NetworkDesignReport:
    """The design checks: A_fi Hurwitz, gamma_i, rho(FA), (2.15), Assumptions 4-7."""
    graph = communication_graph(scenario)
    setups = agent_setups(scenario)
    designs = {
        name: AgentDesign(s.model.A, s.model.B, s.model.C, s.gains.K1, s.gains.K2) for name, s in setups.items()
    }
    q = scenario.controller.lyapunov_q_scale
    Q = {name: q * np.eye(s.model.n_states + 1) for name, s in setups.items()}
    return check_network(graph, designs, Q)


def make_agents(scenario: Scenario) -> dict[str, DistributedAdaptiveAgent]:
    """One Table 2.1 controller per agent, designed on the nominal model (P from Q = q I)."""
    agents = {}
    q = scenario.controller.lyapunov_q_scale
    for name, setup in agent_setups(scenario).items():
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
