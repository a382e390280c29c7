"""Which laws the compiled kernel implements, and the kernel's view of them.

The kernel (``kernel.c``) runs a law only if it implements *that* law exactly: each entry of
:data:`KERNEL_LAWS` maps a built-in Law class (by identity, not by name, so a user's
subclass or a law that merely shares a name is never run as something else) to the kernel's
law kind. Anything else runs in the Python dispatcher, which is the reference.
"""

from __future__ import annotations

from mjbench.control.agent_law import DistributedAdaptiveAgent


def _kernel_law_classes() -> dict[type, int]:
    from mjbench.laws.thesis import ThesisLaw

    return {ThesisLaw: 0}


def kernel_agents(agents: dict) -> tuple[dict | None, str]:
    """(the DistributedAdaptiveAgents the kernel is built from, "") if the kernel implements
    every agent's law exactly, else (None, why not)."""
    known = _kernel_law_classes()
    out = {}
    for name, law in agents.items():
        if isinstance(law, DistributedAdaptiveAgent):
            out[name] = law
            continue
        if type(law) not in known:
            label = getattr(type(law), "name", "") or type(law).__name__
            return None, f"the compiled kernel does not implement law {label!r} (agent {name!r}); it runs in Python"
        out[name] = law.agent
    return out, ""
