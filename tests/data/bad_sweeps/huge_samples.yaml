# expect: samples: Input should be less than or equal to 20000
base: base/short.yaml
method: lhs
samples: 1000000000
axes:
  - {key: uncertainty.cable.stiffness_n_per_m, low: 0.0, high: 2.0}
