"""The distributed adaptive controller of thesis Ch. 2 as plain numpy/scipy (no MuJoCo).

Modules:

* :mod:`~mjbench.control.graph`: the communication graph, F, rho(F A), Assumption 4.
* :mod:`~mjbench.control.design`: reference-model matrices (eq. 2.6, 2.10-2.12), the
  Lyapunov solution P, gamma_i (eq. 2.14), Assumptions 5-7, condition (2.15), LQR gains.
* :mod:`~mjbench.control.projection`: the projection operator (eq. 2.1-2.2).
* :mod:`~mjbench.control.agent_law`: one agent's Table 2.1 law (eq. 2.6-2.8, 2.17, 2.19, 2.20).
* :mod:`~mjbench.control.gains`: Table 2.4.

The names below load on first use.
"""

from mjbench._exports import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(__name__, {
    "DistributedAdaptiveAgent": "mjbench.control.agent_law:DistributedAdaptiveAgent",
    "bias_and_state": "mjbench.control.agent_law:bias_and_state",
    "AgentDesign": "mjbench.control.design:AgentDesign",
    "AgentDesignReport": "mjbench.control.design:AgentDesignReport",
    "NetworkDesignReport": "mjbench.control.design:NetworkDesignReport",
    "ReferenceModelMatrices": "mjbench.control.design:ReferenceModelMatrices",
    "check_agent": "mjbench.control.design:check_agent",
    "check_network": "mjbench.control.design:check_network",
    "coupled_reference_matrix": "mjbench.control.design:coupled_reference_matrix",
    "hinf_norm": "mjbench.control.design:hinf_norm",
    "hinf_norm_and_peak": "mjbench.control.design:hinf_norm_and_peak",
    "lqr_gains": "mjbench.control.design:lqr_gains",
    "lyapunov_P": "mjbench.control.design:lyapunov_P",
    "reference_model_matrices": "mjbench.control.design:reference_model_matrices",
    "TABLE_2_4": "mjbench.control.gains:TABLE_2_4",
    "THESIS_AGENT_KINDS": "mjbench.control.gains:THESIS_AGENT_KINDS",
    "AgentGains": "mjbench.control.gains:AgentGains",
    "table_2_4_gains": "mjbench.control.gains:table_2_4_gains",
    "CommunicationGraph": "mjbench.control.graph:CommunicationGraph",
    "chain": "mjbench.control.graph:chain",
    "ring": "mjbench.control.graph:ring",
    "convex_bound_function": "mjbench.control.projection:convex_bound_function",
    "convex_bound_gradient": "mjbench.control.projection:convex_bound_gradient",
    "proj": "mjbench.control.projection:proj",
    "proj_m": "mjbench.control.projection:proj_m",
})
