# Time-varying inputs the YAML can express without code: the command ramps from 0 to 2 over
# [20, 40] s (piecewise_linear), the disturbance steps to 3 at 10 s, becomes a sine burst on
# [60, 120) s and steps back down at 150 s. A random 30-node tree (seeded). Corollary 1's bound
# on x(t) - J^-1 [gamma1 b, d - b] u*(t) is checked along the whole run; after 150 s the inputs
# are constant again, and the final state is Theorem 1's.
kind: network
name: random_tree_piecewise_inputs
description: "random 30-node tree, driver 1, misbehaving 17; steps, ramps and a sine burst"
graph:
  generator: {type: random_tree, n: 30, seed: 7}
driver: 1
misbehaving: 17
gamma1: 2.0
gamma2: 0.5
command: {type: piecewise_linear, points: [[20.0, 0.0], [40.0, 2.0]]}
disturbance:
  - {type: step, value: 3.0, time_s: 10.0}
  - {type: sine, amplitude: 1.5, frequency_rad_s: 0.5, start_s: 60.0, end_s: 120.0}
  - {type: step, value: -2.0, time_s: 150.0}
initial_state: {x: {type: uniform, low: -1.0, high: 1.0}, z: 0.0}
seed: 11
duration_s: 3000.0
output: {samples: 6001}
