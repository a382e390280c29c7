# Adverse condition: the link agent1 -> agent2 delays messages by 2 s
# The paper experiment for 150 s with one fault active from 40 s to 110 s.
base: ../paper.yaml
name: adverse_link_delay
description: "the link agent1 -> agent2 delays messages by 2 s"
duration: 150.0
faults:
  - {kind: link_delay, sender: agent1, receiver: agent2, delay_s: 2.0, start_s: 40.0, end_s: 110.0}
