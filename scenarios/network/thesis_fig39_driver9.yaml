# The 16-agent tree of thesis Fig. 3.1. The figure is not listed in the text; the examples fix
# what matters (thesis Sec. 3.5-3.6, docs/network.md): the path 9-5-4-2-16, node 13 hanging off 9,
# {1, 6, 14} off 4, {3, 7, 11} off 2 and {8, 10, 12, 15} off 16. How the nodes inside each
# branch are joined is a reconstruction; steady states do not depend on it (Theorem 2),
# transients do.
#
# Thesis Sec. 3.6, Figs. 3.8-3.9: driver 9, misbehaving 16, c = 7, w = 3, gamma1 = gamma2 = 1.
# Theorem 2 along the path 9-5-4-2-16: 7, 10, 13, 16, 19; the branches take their path vertex's
# value (13 -> 7; 1, 6, 14 -> 13; 3, 7, 11 -> 16; 8, 10, 12, 15 -> 19).
kind: network
name: thesis_fig39_driver9
description: "Fig. 3.9: driver 9, misbehaving 16, c = 7, w = 3 -> 7 / 10 / 13 / 16 / 19"
graph:
  edges: [[9, 5], [5, 4], [4, 2], [2, 16],
          [9, 13],
          [4, 1], [4, 6], [6, 14],
          [2, 3], [2, 7], [7, 11],
          [16, 8], [16, 10], [8, 12], [10, 15]]
driver: 9
misbehaving: 16
gamma1: 1.0
gamma2: 1.0
command: 7.0
disturbance: 3.0
initial_state: {x: {type: uniform, low: -1.0, high: 1.0}}
seed: 3
duration_s: 800.0
output: {samples: 4001}
