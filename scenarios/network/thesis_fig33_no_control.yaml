# The 16-agent tree of thesis Fig. 3.1. The figure is not listed in the text; the examples fix
# what matters (thesis Sec. 3.5-3.6, docs/network.md): the path 9-5-4-2-16, node 13 hanging off 9,
# {1, 6, 14} off 4, {3, 7, 11} off 2 and {8, 10, 12, 15} off 16. How the nodes inside each
# branch are joined is a reconstruction; steady states do not depend on it (Theorem 2),
# transients do.
#
# Thesis Sec. 3.3, Fig. 3.3: node 16 misbehaves with w(t) = 1 + sin t and no control input is
# applied (eq. 3.3). Initial states uniform in [-1, 1]. The average grows like (t + 1 - cos t) / 16
# (eq. 3.6): x(t) is unbounded.
kind: network
name: thesis_fig33_no_control
description: "Fig. 3.3: misbehaving node 16, w = 1 + sin t, no driver: divergence"
graph:
  edges: [[9, 5], [5, 4], [4, 2], [2, 16],
          [9, 13],
          [4, 1], [4, 6], [6, 14],
          [2, 3], [2, 7], [7, 11],
          [16, 8], [16, 10], [8, 12], [10, 15]]
driver: null
misbehaving: 16
disturbance: [1.0, {type: sine, amplitude: 1.0, frequency_rad_s: 1.0}]
initial_state: {x: {type: uniform, low: -1.0, high: 1.0}}
seed: 3
duration_s: 100.0
output: {samples: 2001}
