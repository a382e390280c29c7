# Adverse condition: agent 3's motor keeps only 70 % of its effectiveness (at 50 % the pendulum falls)
# The paper experiment for 150 s with one fault active from 40 s to 110 s.
base: ../paper.yaml
name: adverse_actuator_gain
description: "agent 3's motor keeps only 70 % of its effectiveness (at 50 % the pendulum falls)"
duration: 150.0
faults:
  - {kind: actuator_gain, agent: agent3, gain: 0.7, start_s: 40.0, end_s: 110.0}
