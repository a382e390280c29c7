# expect: a grid axis needs values
base: base/short.yaml
axes:
  - {key: uncertainty.cable.stiffness_n_per_m, low: 0.0, high: 2.0}
