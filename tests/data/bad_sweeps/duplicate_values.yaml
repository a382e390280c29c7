# expect: gives the same run as point 0
base: base/short.yaml
axes:
  - {key: uncertainty.cable.stiffness_n_per_m, values: [0.5, 0.5]}
