# expect: there is no link agent3 -> agent1
faults: [{kind: link_cut, sender: agent3, receiver: agent1}]
