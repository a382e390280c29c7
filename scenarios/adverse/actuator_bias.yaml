# Adverse condition: agent 2's amplifier adds 1.5 V (a misbehaving cart)
# The paper experiment for 150 s with one fault active from 40 s to 110 s.
base: ../paper.yaml
name: adverse_actuator_bias
description: "agent 2's amplifier adds 1.5 V (a misbehaving cart)"
duration: 150.0
faults:
  - {kind: actuator_bias, agent: agent2, volts: 1.5, start_s: 40.0, end_s: 110.0}
