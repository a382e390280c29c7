# Adverse condition: agent 2's cart encoder freezes
# The paper experiment for 150 s with one fault active from 40 s to 110 s.
base: ../paper.yaml
name: adverse_sensor_stuck
description: "agent 2's cart encoder freezes"
duration: 150.0
faults:
  - {kind: sensor_stuck, agent: agent2, channel: position, start_s: 40.0, end_s: 110.0}
