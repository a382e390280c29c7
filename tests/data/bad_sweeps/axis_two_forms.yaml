# expect: an axis is key + values
base: base/short.yaml
axes:
  - {key: uncertainty.cable.stiffness_n_per_m, values: [0.0], low: 0.0, high: 2.0}
