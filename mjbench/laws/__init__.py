"""Control laws: the public API for writing one, the registry, and the built-in baselines.

Write a law (docs/laws.md)::

    from mjbench.laws import Command, Law, LogField

    class MyLaw(Law):
        name = "my_law"
        summary = "one line for mjbench laws"
        fields = (LogField("r_m", "m", "what I track"),)

        def __init__(self, gain: float = 1.0):     # settings
            self.gain = gain

        def setup(self, context):                  # AgentContext: own model, gains, neighbours
            self.context = context

        def step(self, inputs):                    # Inputs: time, own readings, messages
            ...
            return Command(voltage_v, message, reference_m)

Then ``mjbench run SCENARIO --plugin my_law.py --set controller.law=my_law``, or from Python
``mjbench.laws.run(scenario, law=MyLaw)``.
"""

from mjbench.laws.api import AgentContext, Command, Inputs, Law, LawError, LogField, Tunable
from mjbench.laws.registry import ENTRY_POINT_GROUP, available_laws, get_law, load_plugin, register_law


def __getattr__(name):  # the run helpers import the simulator: only when asked for
    if name in ("run", "compare"):
        from mjbench.laws import python_api

        return getattr(python_api, name)
    raise AttributeError(name)


__all__ = [
    "AgentContext",
    "Command",
    "ENTRY_POINT_GROUP",
    "Inputs",
    "Law",
    "LawError",
    "LogField",
    "available_laws",
    "compare",
    "get_law",
    "load_plugin",
    "register_law",
    "run",
    "Tunable",
]
