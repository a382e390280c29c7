# Beyond the thesis: a ring of 8, driver 1, misbehaving 5. Two paths of length 4 join them, so
# the tree formula would give x*_5 = c + 4 w; Theorem 1 gives c + R_eff(1, 5) w = c + 2 w
# (two 4-ohm paths in parallel). Largest deviation |w| R_eff, at node 5 only.
kind: network
name: ring_nonunique_path
description: "ring of 8, driver 1, misbehaving 5, c = 0, w = 1: x*_5 = R_eff = 2, not d_G = 4"
graph:
  generator: {type: ring, n: 8}
driver: 1
misbehaving: 5
command: 0.0
disturbance: 1.0
duration_s: 400.0
output: {samples: 2001}
