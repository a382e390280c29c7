# Beyond the thesis: if any one agent of the Fig. 3.1 tree may misbehave (|w| = 1), where do
# k drivers keep the worst steady-state deviation smallest? k = 1 gives the tree's centre
# (minimum eccentricity, Corollary 3); --place 2 or --set placement.drivers=3 asks for more.
kind: network
name: fig31_placement_worst_case
description: "worst case over all misbehaving agents, Fig. 3.1 tree"
graph:
  edges: [[9, 5], [5, 4], [4, 2], [2, 16],
          [9, 13],
          [4, 1], [4, 6], [6, 14],
          [2, 3], [2, 7], [7, 11],
          [16, 8], [16, 10], [8, 12], [10, 15]]
driver: 4
misbehaving: 16
command: 0.0
disturbance: 1.0
duration_s: 600.0
output: {samples: 1201}
placement: {drivers: 1, misbehaving: all, mode: any_one, disturbance: 1.0}
