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
``mjbench.laws.run(scenario, law=MyLaw)`` (also ``mjbench.run``). The names load on first use.
"""

from mjbench._exports import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(__name__, {
    "AgentContext": "mjbench.laws.api:AgentContext",
    "Command": "mjbench.laws.api:Command",
    "Inputs": "mjbench.laws.api:Inputs",
    "Law": "mjbench.laws.api:Law",
    "LawError": "mjbench.laws.api:LawError",
    "LogField": "mjbench.laws.api:LogField",
    "Tunable": "mjbench.laws.api:Tunable",
    "ENTRY_POINT_GROUP": "mjbench.laws.registry:ENTRY_POINT_GROUP",
    "available_laws": "mjbench.laws.registry:available_laws",
    "get_law": "mjbench.laws.registry:get_law",
    "load_plugin": "mjbench.laws.registry:load_plugin",
    "register_law": "mjbench.laws.registry:register_law",
    "make_laws": "mjbench.laws.build:make_laws",
    # the run helpers import the simulator: only when asked for
    "run": "mjbench.laws.python_api:run",
    "compare": "mjbench.laws.python_api:compare",
})
