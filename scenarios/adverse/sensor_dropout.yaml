# Adverse condition: agent 1's pendulum encoder loses 90 % of its samples
# The paper experiment for 150 s with one fault active from 40 s to 110 s.
base: ../paper.yaml
name: adverse_sensor_dropout
description: "agent 1's pendulum encoder loses 90 % of its samples"
duration: 150.0
faults:
  - {kind: sensor_dropout, agent: agent1, channel: angle, probability: 0.9, start_s: 40.0, end_s: 110.0}
