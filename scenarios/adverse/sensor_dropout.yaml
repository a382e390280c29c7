# Adverse condition: agent 1's pendulum encoder loses 93 % of its samples
# The paper experiment for 150 s with one fault active from 40 s to 110 s.
# On the default 2nd-order 10 Hz velocity filter the former 90 % moves RMS theta by only 1-5 %;
# 93 % gives x2.2-4.9 (5 seeds and a perturbed start), 94 % makes the pendulum fall in one
# seed of three and 95 % in every run tried (docs/adverse.md).
base: ../paper.yaml
name: adverse_sensor_dropout
description: "agent 1's pendulum encoder loses 93 % of its samples"
duration: 150.0
faults:
  - {kind: sensor_dropout, agent: agent1, channel: angle, probability: 0.93, start_s: 40.0, end_s: 110.0}
