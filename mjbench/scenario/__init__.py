"""Scenario files: strict, validated, frozen configuration loaded from YAML."""

from mjbench.scenario.loader import load_scenario, load_scenario_text
from mjbench.scenario.schema import Scenario

__all__ = ["Scenario", "load_scenario", "load_scenario_text"]
