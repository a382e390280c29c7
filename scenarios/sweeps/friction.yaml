# Do the thesis' Sec. 2.6 claims hold across friction and cable levels?
# 5 friction levels (Coulomb / static, static = 1.4 x Coulomb) x 3 cable stiffnesses, adaptation
# off and on, 150 s each: 30 runs, about 25 s on 2 cores (measured; docs/sweeps.md).
#   mjbench sweep scenarios/sweeps/friction.yaml --out runs/sweeps/friction
# Claims checked per point (summary.json "claims"): agents 1 and 3 improve, agent 3 the most,
# agent 2 unchanged, the weights of agents 1 and 3 reach W_max.
name: friction
description: >-
  The paper comparison at Coulomb friction 0.25-2 N and cable stiffness 0-2 N/m.
base: ../paper.yaml
duration: 150.0
method: grid
axes:
  - name: friction
    keys:                                   # zipped: the n-th friction level sets both
      uncertainty.friction.coulomb_n: [0.25, 0.5, 1.0, 1.5, 2.0]
      uncertainty.friction.static_n: [0.35, 0.7, 1.4, 2.1, 2.8]
  - name: cable_stiffness
    key: uncertainty.cable.stiffness_n_per_m
    values: [0.0, 0.5, 2.0]
repetitions: 1
seed: 0
arms: [adaptive_off, adaptive_on]
claims: thesis
