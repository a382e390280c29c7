# Adverse condition: agent 3's pendulum encoder gets 10 mrad of white noise (about 6.5 counts)
# The paper experiment for 150 s with one fault active from 40 s to 110 s.
# The default 2nd-order 10 Hz velocity filter rejects encoder noise far better than the former
# 1st-order 50 Hz one: 3 mrad (this scenario's former level, RMS theta x1.79 then) now moves
# RMS theta by 3 %, 10 mrad by x1.20-1.25 (5 seeds), and even 50 mrad does not make the
# pendulum fall (docs/adverse.md).
base: ../paper.yaml
name: adverse_sensor_noise
description: "agent 3's pendulum encoder gets 10 mrad of white noise"
duration: 150.0
faults:
  - {kind: sensor_noise, agent: agent3, channel: angle, std: 0.010, start_s: 40.0, end_s: 110.0}
