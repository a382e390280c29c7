"""Scenario files: strict, validated, frozen configuration loaded from YAML."""

from mjbench._exports import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(__name__, {
    "Scenario": "mjbench.scenario.schema:Scenario",
    "load_scenario": "mjbench.scenario.loader:load_scenario",
    "load_scenario_text": "mjbench.scenario.loader:load_scenario_text",
    "ScenarioParts": "mjbench.scenario.parts:ScenarioParts",
    "resolve": "mjbench.scenario.parts:resolve",
    "plant_parts": "mjbench.scenario.parts:plant_parts",
})
