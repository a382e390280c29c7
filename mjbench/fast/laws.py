"""Which laws the compiled kernel implements, and the kernel's view of them.

The kernel (``kernel.c``) runs a law only if it implements *that* law exactly: each entry of
:func:`kernel_law_classes` maps a built-in Law class (by identity, not by name, so a user's
subclass or a law that merely shares a name is never run as something else) to the kernel's
law kind (:data:`LAW_KINDS`, the ``L_*`` of ``kernel.c``). Anything else runs in the Python
dispatcher, which is the reference.

A bare :class:`~mjbench.control.agent_law.DistributedAdaptiveAgent` (what
:func:`mjbench.control.from_scenario.make_agents` builds; the batch, the benchmark and older
scripts pass those) is the thesis law, as the reference dispatcher wraps it.
"""

from __future__ import annotations

from mjbench.control.agent_law import DistributedAdaptiveAgent

# the kernel's law kinds (enum L_* in kernel.c), by the Python law's registry name
LAW_KINDS = {"thesis": 0, "sigma_mod": 1, "e_mod": 2, "friction_comp": 3, "consensus": 4, "lqr_centralized": 5,
             "dob": 6, "super_twisting": 7, "l1_adaptive": 8, "learned": 9, "external": 10}
# L_EXTERNAL: an agent whose (vectorized) law runs in Python between the kernel's two lockstep
# phases (mjbench/batch/lockstep.py); no Law class is that kind, so no single run is compiled as it
EXTERNAL = LAW_KINDS["external"]
THESIS_FAMILY = frozenset({0, 1, 2, 3, 6, 7})  # ThesisLaw and its subclasses: reference model, z, W_hat
LEAKY = frozenset({1, 2})  # sigma_mod, e_mod: the leak instead of the projection
L1 = LAW_KINDS["l1_adaptive"]
# the kinds whose states are a DistributedAdaptiveAgent's x_r, z_r, z, W_hat (law.agent): the thesis
# family, and l1_adaptive (its theta_hat in the W_hat slot, its predictor and filter in aux)
AGENT_STATES = THESIS_FAMILY | {L1}


def kernel_law_classes() -> dict[type, int]:
    """{built-in Law class: kernel law kind}: exactly the classes the kernel implements."""
    from mjbench.laws.centralized import CentralizedLQRLaw
    from mjbench.laws.consensus import ConsensusLaw
    from mjbench.laws.dob import DisturbanceObserverLaw
    from mjbench.laws.learned import LearnedPolicyLaw
    from mjbench.laws.l1_adaptive import L1AdaptiveLaw
    from mjbench.laws.lqi import DistributedLQILaw
    from mjbench.laws.super_twisting import SuperTwistingLaw
    from mjbench.laws.thesis import EModificationLaw, FrictionCompensationLaw, SigmaModificationLaw, ThesisLaw

    classes = (ThesisLaw, SigmaModificationLaw, EModificationLaw, FrictionCompensationLaw, ConsensusLaw,
               CentralizedLQRLaw, DisturbanceObserverLaw, SuperTwistingLaw, L1AdaptiveLaw,
               LearnedPolicyLaw)
    # the distributed LQI is the consensus law's step with its own gains (mjbench/laws/lqi.py)
    return {**{cls: LAW_KINDS[cls.name] for cls in classes}, DistributedLQILaw: LAW_KINDS["consensus"]}


class ExternalAgent:
    """The kernel's stand-in for an agent whose law is stepped from Python (L_EXTERNAL): its
    context (sizes, in-neighbours, leader link) and the message it broadcasts before its first
    tick (m). Only :mod:`mjbench.batch.lockstep` builds networks of these."""

    def __init__(self, context, initial_message: float):
        self.context = context
        self.message = float(initial_message)

    def initial_message(self) -> float:
        return self.message


def law_kind(law) -> int:
    """The kernel law kind of a law object (or of a bare DistributedAdaptiveAgent: the thesis law).

    Raises:
        ValueError: a law the kernel does not implement (see :func:`kernel_agents`).
    """
    if type(law) is DistributedAdaptiveAgent:
        return LAW_KINDS["thesis"]
    if type(law) is ExternalAgent:
        return EXTERNAL
    kind = kernel_law_classes().get(type(law))
    if kind is None:
        raise ValueError(f"the compiled kernel does not implement law {_label(law)!r}")
    return kind


def _label(law) -> str:
    return getattr(type(law), "name", "") or type(law).__name__


def _why_not(law) -> str:
    """"" if the kernel can run this (set-up) law object exactly, else why not."""
    from mjbench.laws.api import AdaptationSchedule

    kind = kernel_law_classes().get(type(law))
    if kind is None:
        return f"the compiled kernel does not implement law {_label(law)!r}"
    context = getattr(law, "context", None)
    if context is None:
        return f"law {_label(law)!r} is not set up (no context)"
    if kind in AGENT_STATES:
        from mjbench.control.agent_law import bias_and_state
        from mjbench.laws.thesis import _LeakyAgent

        agent = getattr(law, "agent", None)
        if type(agent) is not (_LeakyAgent if kind in LEAKY else DistributedAdaptiveAgent):
            return f"law {_label(law)!r}: its agent is a {type(agent).__name__}, not the one the kernel implements"
        if agent.basis is not bias_and_state:
            return f"law {_label(law)!r}: the kernel implements only the basis sigma = [1, x] (bias_and_state)"
        if type(context.adaptation) is not AdaptationSchedule:
            return f"law {_label(law)!r}: the kernel needs an AdaptationSchedule, got {type(context.adaptation).__name__}"
    if kind == LAW_KINDS["learned"]:
        from mjbench.laws.learned import Network, ResidualPolicy

        policy = getattr(law, "policy", None)
        if type(policy) is not ResidualPolicy or type(policy.network) is not Network:
            return f"law {_label(law)!r}: its policy is not the ResidualPolicy the kernel implements"
    if kind == LAW_KINDS["lqr_centralized"] and not context.all_models:
        return f"law {_label(law)!r} has no global context"
    return ""


def kernel_agents(agents: dict) -> tuple[dict | None, str]:
    """(the laws the kernel is built from, "") if the kernel implements every agent's law
    exactly, else (None, why not, naming the law and the agent).

    The dict returned maps each agent name to its law object itself (or to the bare
    DistributedAdaptiveAgent it was given): :class:`~mjbench.fast.dispatcher.FastNetworkDispatcher`
    reads the law's kind, settings, matrices and present states from it."""
    out = {}
    for name, law in agents.items():
        if type(law) is DistributedAdaptiveAgent:
            out[name] = law
            continue
        if isinstance(law, DistributedAdaptiveAgent):
            return None, (f"the compiled kernel does not implement {type(law).__name__} (a subclass of "
                          f"DistributedAdaptiveAgent; agent {name!r}); it runs in Python")
        why = _why_not(law)
        if why:
            return None, f"{why} (agent {name!r}); it runs in Python"
        out[name] = law
    return out, ""
