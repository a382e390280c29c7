# Adverse condition: agent 1 sends its out-neighbour a reference output 3 cm off
# The paper experiment for 150 s with one fault active from 40 s to 110 s.
base: ../paper.yaml
name: adverse_false_reference
description: "agent 1 sends its out-neighbour a reference output 3 cm off"
duration: 150.0
faults:
  - {kind: false_reference, agent: agent1, offset_m: 0.03, start_s: 40.0, end_s: 110.0}
