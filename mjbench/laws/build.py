"""Build one law instance per agent from a scenario: contexts from the nominal design.

The context of agent i (:class:`~mjbench.laws.api.AgentContext`) is made from what
:mod:`mjbench.control.network_setup` designs: the nominal model (eq. 2.22-2.24), the gains
(Table 2.4, overrides or LQR), the graph's in-neighbours, weights and leader link. Each agent
gets a deep copy of one configured prototype, so nothing leaks between agents or runs.
"""

from __future__ import annotations

import copy

import numpy as np

from mjbench.laws.api import AgentContext, Law, LawError
from mjbench.laws.registry import get_law, instantiate


def law_prototype(scenario, law=None) -> Law:
    """The configured (not yet set up) law: ``law`` (a name, a Law subclass or an instance) or
    the scenario's ``controller.law`` with ``controller.law_settings``."""
    settings = dict(scenario.controller.law_settings)
    if law is None:
        return instantiate(get_law(scenario.controller.law), settings)
    if isinstance(law, str):
        return instantiate(get_law(law), settings if law == scenario.controller.law else {})
    if isinstance(law, type):
        if not issubclass(law, Law):
            raise LawError(f"law: {law.__name__} is not a subclass of mjbench.laws.Law")
        return instantiate(law, {})
    if isinstance(law, Law):
        return law
    raise LawError(f"law: expected a law name, a Law subclass or a Law instance, got {type(law).__name__}")


def agent_contexts(scenario, *, information: str = "local", resolved=None) -> dict:
    """One AgentContext per agent, in cart order. ``resolved``: the scenario's
    :class:`~mjbench.scenario.parts.ScenarioParts` when the caller has them (else made here)."""
    from mjbench.control.network_setup import agent_setups
    from mjbench.scenario.parts import resolve
    from mjbench.laws.api import AdaptationSchedule

    parts = resolved or resolve(scenario)
    graph = parts.graph
    setups = agent_setups(parts.plant, parts.gains)
    schedule = AdaptationSchedule(scenario.adaptation.mode, scenario.adaptation.switch_time_s)
    force_per_volt = parts.plant.motor.force_per_volt_n
    names = tuple(graph.names)
    models = tuple((s.model.A, s.model.B, s.model.C) for s in (setups[n] for n in names))
    contexts = {}
    for index, name in enumerate(names):
        s = setups[name]
        g = s.gains
        global_view = information == "global"
        contexts[name] = AgentContext(
            name=name,
            index=index,
            A=_frozen(s.model.A),
            B=_frozen(s.model.B),
            C=_frozen(s.model.C),
            state_names=tuple(s.model.state_names),
            K1=_frozen(g.K1),
            K2=_frozen(g.K2),
            Gamma_W=_frozen(g.Gamma_W),
            w_max=float(g.w_max),
            projection_epsilon=float(g.eps),
            lyapunov_q_scale=float(scenario.controller.lyapunov_q_scale),
            in_neighbours=tuple(graph.in_neighbours(name)),
            in_weights=tuple(float(w) for w in graph.in_weights(name)),
            hears_leader=bool(graph.leader_gain(name)) or global_view,
            period_s=float(scenario.control.period_s),
            voltage_limit_v=float(scenario.platform.motor.voltage_limit_v),
            force_per_volt_n=float(force_per_volt),
            adaptation=schedule,
            all_agents=names if global_view else (),
            all_models=tuple(tuple(_frozen(m) for m in abc) for abc in models) if global_view else (),
            all_state_names=tuple(tuple(setups[n].model.state_names) for n in names) if global_view else (),
        )
    return contexts


def _frozen(array) -> np.ndarray:
    out = np.array(array, dtype=float)
    out.setflags(write=False)
    return out


def make_laws(scenario, law=None, *, resolved=None) -> dict[str, Law]:
    """Set-up law instances by agent name (graph order); see :func:`law_prototype`.
    ``resolved``: the scenario's parts when the caller has them (:func:`mjbench.scenario.parts.resolve`)."""
    prototype = law_prototype(scenario, law)
    name = getattr(type(prototype), "name", "") or type(prototype).__name__
    information = getattr(type(prototype), "information", "local")
    if information not in ("local", "global"):
        raise LawError(f"law {name!r}: information must be 'local' or 'global', got {information!r}")
    laws = {}
    for agent, context in agent_contexts(scenario, information=information, resolved=resolved).items():
        instance = copy.deepcopy(prototype)
        try:
            instance.setup(context)
        except LawError:
            raise
        except Exception as error:  # noqa: BLE001 - a law's bug, reported by name
            raise LawError(f"law {name!r}, agent {agent!r}: setup() raised {type(error).__name__}: {error}") from None
        laws[agent] = instance
    return laws
