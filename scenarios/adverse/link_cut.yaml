# Adverse condition: the leader's link to agent1 is cut
# The paper experiment for 150 s with one fault active from 40 s to 110 s.
base: ../paper.yaml
name: adverse_link_cut
description: "the leader's link to agent1 is cut"
duration: 150.0
faults:
  - {kind: link_cut, sender: leader, receiver: agent1, start_s: 40.0, end_s: 110.0}
