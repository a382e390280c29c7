# The 16-agent tree of thesis Fig. 3.1. The figure is not listed in the text; the examples fix
# what matters (thesis Sec. 3.5-3.6, docs/network.md): the path 9-5-4-2-16, node 13 hanging off 9,
# {1, 6, 14} off 4, {3, 7, 11} off 2 and {8, 10, 12, 15} off 16. How the nodes inside each
# branch are joined is a reconstruction; steady states do not depend on it (Theorem 2),
# transients do.
#
# Thesis Sec. 3.6, Figs. 3.4-3.5: node 16 misbehaves with w(t) = 1 + sin t, node 4 is the driver,
# c = 5, gamma1 = gamma2 = 1: every trajectory stays bounded (Lemma 1, Remark 1). Corollary 1
# bounds x(t) - J^-1 [gamma1 b, d - b] u*(t).
kind: network
name: thesis_fig35_driver4_bounded
description: "Fig. 3.5: misbehaving node 16, w = 1 + sin t, driver 4, c = 5: bounded"
graph:
  edges: [[9, 5], [5, 4], [4, 2], [2, 16],
          [9, 13],
          [4, 1], [4, 6], [6, 14],
          [2, 3], [2, 7], [7, 11],
          [16, 8], [16, 10], [8, 12], [10, 15]]
driver: 4
misbehaving: 16
gamma1: 1.0
gamma2: 1.0
command: 5.0
disturbance: [1.0, {type: sine, amplitude: 1.0, frequency_rad_s: 1.0}]
initial_state: {x: {type: uniform, low: -1.0, high: 1.0}}
seed: 3
duration_s: 400.0
output: {samples: 4001}
