"""Adverse conditions staged from a scenario: sensor, actuator and communication faults; run monitors."""
