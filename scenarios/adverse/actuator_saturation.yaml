# Adverse condition: agent 1's amplifier saturates at 4 V
# The paper experiment for 150 s with one fault active from 40 s to 110 s.
base: ../paper.yaml
name: adverse_actuator_saturation
description: "agent 1's amplifier saturates at 4 V"
duration: 150.0
faults:
  - {kind: actuator_saturation, agent: agent1, limit_v: 4.0, start_s: 40.0, end_s: 110.0}
