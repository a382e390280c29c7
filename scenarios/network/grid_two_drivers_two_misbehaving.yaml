# Beyond the thesis (future work, Sec. 3.7): a 5 x 5 grid with two PI drivers (corners 1 and 25)
# and two misbehaving agents (7 with w = 2, 19 with w = -1), J = L + gamma1 (b1 b1^T + b2 b2^T).
# The steady state x* = 1 c + J^-1 (I - B (B^T J^-1 B)^-1 B^T J^-1) D w; both drivers sit at c.
# The placement section asks where 3 drivers should go if any one agent may misbehave.
kind: network
name: grid_two_drivers_two_misbehaving
description: "5x5 grid, drivers 1 and 25, misbehaving 7 (w = 2) and 19 (w = -1), c = 1"
graph:
  generator: {type: grid, rows: 5, cols: 5}
driver: [1, 25]
misbehaving: [7, 19]
command: 1.0
disturbance: 2.0
disturbance_by_node: {19: -1.0}
duration_s: 300.0
output: {samples: 1501}
placement: {drivers: 3, misbehaving: all, mode: any_one, disturbance: 1.0}
