# Adverse condition: agent 3's amplifier has a 0.3 V dead zone
# The paper experiment for 150 s with one fault active from 40 s to 110 s.
base: ../paper.yaml
name: adverse_actuator_deadzone
description: "agent 3's amplifier has a 0.3 V dead zone"
duration: 150.0
faults:
  - {kind: actuator_deadzone, agent: agent3, width_v: 0.3, start_s: 40.0, end_s: 110.0}
