# Adverse condition: agent 3's pendulum encoder gets 3 mrad of white noise (at 5 mrad the pendulum falls)
# The paper experiment for 150 s with one fault active from 40 s to 110 s.
base: ../paper.yaml
name: adverse_sensor_noise
description: "agent 3's pendulum encoder gets 3 mrad of white noise (at 5 mrad the pendulum falls)"
duration: 150.0
faults:
  - {kind: sensor_noise, agent: agent3, channel: angle, std: 0.003, start_s: 40.0, end_s: 110.0}
