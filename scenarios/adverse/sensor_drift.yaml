# Adverse condition: agent 1's cart encoder drifts by 0.5 mm/s
# The paper experiment for 150 s with one fault active from 40 s to 110 s.
base: ../paper.yaml
name: adverse_sensor_drift
description: "agent 1's cart encoder drifts by 0.5 mm/s"
duration: 150.0
faults:
  - {kind: sensor_drift, agent: agent1, channel: position, rate_per_s: 0.0005, start_s: 40.0, end_s: 110.0}
