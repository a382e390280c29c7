# Beyond the thesis (its Sec. 3.7 conjecture): the Fig. 3.1 tree with four extra edges that close
# cycles inside the parts V_k (1-6, 3-11, 8-10, 12-15) but leave the path 9-5-4-2-16 the only
# driver-misbehaver path. The tree formula x*_i = c + d_G(v_d, v_k) w still holds exactly
# (report.json: path_formula_on_cyclic_graph): 7 / 10 / 13 / 16 / 19 as in Fig. 3.9.
kind: network
name: fig31_cycles_unique_path
description: "Fig. 3.1 tree + cycles off the path, driver 9, c = 7, w = 3: the tree formula holds"
graph:
  edges: [[9, 5], [5, 4], [4, 2], [2, 16],
          [9, 13],
          [4, 1], [4, 6], [6, 14],
          [2, 3], [2, 7], [7, 11],
          [16, 8], [16, 10], [8, 12], [10, 15],
          [1, 6], [3, 11], [8, 10], [12, 15]]
driver: 9
misbehaving: 16
command: 7.0
disturbance: 3.0
duration_s: 800.0
output: {samples: 2001}
