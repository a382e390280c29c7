"""The distributed adaptive controller of thesis Ch. 2 as plain numpy/scipy (no MuJoCo).

Modules:

* :mod:`~mjbench.control.graph`: the communication graph, F, rho(F A), Assumption 4.
* :mod:`~mjbench.control.design`: reference-model matrices (eq. 2.6, 2.10-2.12), the
  Lyapunov solution P, gamma_i (eq. 2.14), Assumptions 5-7, condition (2.15), LQR gains.
* :mod:`~mjbench.control.projection`: the projection operator (eq. 2.1-2.2).
* :mod:`~mjbench.control.agent_law`: one agent's Table 2.1 law (eq. 2.6-2.8, 2.17, 2.19, 2.20).
* :mod:`~mjbench.control.gains`: Table 2.4.
"""

from mjbench.control.agent_law import DistributedAdaptiveAgent, bias_and_state
from mjbench.control.design import (
    AgentDesign,
    AgentDesignReport,
    NetworkDesignReport,
    ReferenceModelMatrices,
    check_agent,
    check_network,
    coupled_reference_matrix,
    hinf_norm,
    hinf_norm_and_peak,
    lqr_gains,
    lyapunov_P,
    reference_model_matrices,
)
from mjbench.control.gains import TABLE_2_4, THESIS_AGENT_KINDS, AgentGains, table_2_4_gains
from mjbench.control.graph import CommunicationGraph, chain, ring
from mjbench.control.projection import convex_bound_function, convex_bound_gradient, proj, proj_m

__all__ = [
    "AgentDesign",
    "AgentDesignReport",
    "AgentGains",
    "CommunicationGraph",
    "DistributedAdaptiveAgent",
    "NetworkDesignReport",
    "ReferenceModelMatrices",
    "TABLE_2_4",
    "THESIS_AGENT_KINDS",
    "bias_and_state",
    "chain",
    "check_agent",
    "check_network",
    "convex_bound_function",
    "convex_bound_gradient",
    "coupled_reference_matrix",
    "hinf_norm",
    "hinf_norm_and_peak",
    "lqr_gains",
    "lyapunov_P",
    "proj",
    "proj_m",
    "reference_model_matrices",
    "ring",
    "table_2_4_gains",
]
