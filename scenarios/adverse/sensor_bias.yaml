# Adverse condition: agent 3's cart encoder reads 2 cm too far
# The paper experiment for 150 s with one fault active from 40 s to 110 s.
base: ../paper.yaml
name: adverse_sensor_bias
description: "agent 3's cart encoder reads 2 cm too far"
duration: 150.0
faults:
  - {kind: sensor_bias, agent: agent3, channel: position, value: 0.02, start_s: 40.0, end_s: 110.0}
