# expect: samples: Input should be a valid integer
base: base/short.yaml
method: random
samples: ten
axes:
  - {key: uncertainty.cable.stiffness_n_per_m, low: 0.0, high: 2.0}
