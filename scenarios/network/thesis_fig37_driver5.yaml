# The 16-agent tree of thesis Fig. 3.1. The figure is not listed in the text; the examples fix
# what matters (thesis Sec. 3.5-3.6, docs/network.md): the path 9-5-4-2-16, node 13 hanging off 9,
# {1, 6, 14} off 4, {3, 7, 11} off 2 and {8, 10, 12, 15} off 16. How the nodes inside each
# branch are joined is a reconstruction; steady states do not depend on it (Theorem 2),
# transients do.
#
# Thesis Sec. 3.6, Figs. 3.6-3.7: driver 5, misbehaving 16, c = 5, w = 5, gamma1 = gamma2 = 1.
# Theorem 1: 20 on {16, 8, 10, 12, 15}, 15 on {2, 3, 7, 11}, 10 on {4, 1, 6, 14}, 5 on {5, 9, 13}.
# The slowest mode of A_g is -0.0411 1/s: 600 s bring every state within 1e-7 of x*.
kind: network
name: thesis_fig37_driver5
description: "Fig. 3.7: driver 5, misbehaving 16, c = 5, w = 5 -> 20 / 15 / 10 / 5"
graph:
  edges: [[9, 5], [5, 4], [4, 2], [2, 16],
          [9, 13],
          [4, 1], [4, 6], [6, 14],
          [2, 3], [2, 7], [7, 11],
          [16, 8], [16, 10], [8, 12], [10, 15]]
driver: 5
misbehaving: 16
gamma1: 1.0
gamma2: 1.0
command: 5.0
disturbance: 5.0
initial_state: {x: {type: uniform, low: -1.0, high: 1.0}}
seed: 3
duration_s: 600.0
output: {samples: 3001}
