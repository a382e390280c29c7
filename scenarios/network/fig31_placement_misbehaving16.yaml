# Beyond the thesis: where should the single driver go when node 16 of the Fig. 3.1 tree
# misbehaves? Ranks every other node by the largest steady-state deviation (Theorem 1), with the
# misbehaving agent itself excluded (it cannot be trusted with the controller). On a tree the
# value is d_G(v_d, v_16) |w| (Corollary 3): the neighbours 2, 8 and 10 tie at |w| = 5.
kind: network
name: fig31_placement_misbehaving16
description: "driver placement for misbehaving node 16 (Fig. 3.1 tree), c = 5, w = 5"
graph:
  edges: [[9, 5], [5, 4], [4, 2], [2, 16],
          [9, 13],
          [4, 1], [4, 6], [6, 14],
          [2, 3], [2, 7], [7, 11],
          [16, 8], [16, 10], [8, 12], [10, 15]]
driver: 5
misbehaving: 16
command: 5.0
disturbance: 5.0
duration_s: 600.0
output: {samples: 1201}
placement: {drivers: 1, misbehaving: scenario, mode: any_one, disturbance: 5.0, exclude_misbehaving: true}
