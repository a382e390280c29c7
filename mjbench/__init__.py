"""mjbench: a MuJoCo testbed for distributed and adaptive control of multiagent systems.

Data flow: scenario YAML -> validated Scenario -> model builder (MJCF via MjSpec)
-> simulation with the controllers at the MuJoCo step -> log -> metrics, figures, video.

The main names are here, imported on first use (``import mjbench`` loads no MuJoCo)::

    import mjbench

    scenario = mjbench.load_scenario("paper", ["duration=40"])   # a built-in name or a YAML path
    result = mjbench.run(scenario, out="runs/paper")               # a RunResult, and the run folder
    arms = mjbench.compare("paper", arms="adaptive_off,adaptive_on", out="runs/cmp")

docs/api.md lists every public name of every package, with its signature.
"""

from mjbench._exports import lazy_exports

__version__ = "0.1.0"

__getattr__, __dir__, __all__ = lazy_exports(__name__, {
    # scenarios
    "Scenario": "mjbench.scenario.schema:Scenario",
    "load_scenario": "mjbench.scenario.loader:load_scenario",
    "load_scenario_text": "mjbench.scenario.loader:load_scenario_text",
    # running: run / compare take a Scenario or a path and write the CLI's folders with out=;
    # run_scenario is the core (a Scenario in, a RunResult out, files only through sinks)
    "run": "mjbench.laws.python_api:run",
    "compare": "mjbench.laws.python_api:compare",
    "run_scenario": "mjbench.runner:run_scenario",
    "RunResult": "mjbench.runner:RunResult",
    # writing a law
    "Law": "mjbench.laws.api:Law",
    "AgentContext": "mjbench.laws.api:AgentContext",
    "Inputs": "mjbench.laws.api:Inputs",
    "Command": "mjbench.laws.api:Command",
    "LogField": "mjbench.laws.api:LogField",
    "Tunable": "mjbench.laws.api:Tunable",
    "LawError": "mjbench.laws.api:LawError",
    "register_law": "mjbench.laws.registry:register_law",
    "get_law": "mjbench.laws.registry:get_law",
    "load_plugin": "mjbench.laws.registry:load_plugin",
    "available_laws": "mjbench.laws.registry:available_laws",
    # bad input
    "MjbenchInputError": "mjbench.errors:MjbenchInputError",
})
