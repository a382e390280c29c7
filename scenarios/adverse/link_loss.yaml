# Adverse condition: the link agent2 -> agent3 loses 99.95 % of its messages (at 90 % nothing measurable changes)
# The paper experiment for 150 s with one fault active from 40 s to 110 s.
base: ../paper.yaml
name: adverse_link_loss
description: "the link agent2 -> agent3 loses 99.95 % of its messages (at 90 % nothing measurable changes)"
duration: 150.0
faults:
  - {kind: link_loss, sender: agent2, receiver: agent3, probability: 0.9995, start_s: 40.0, end_s: 110.0}
