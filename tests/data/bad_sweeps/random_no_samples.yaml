# expect: method random needs samples
base: base/short.yaml
method: random
axes:
  - {key: uncertainty.cable.stiffness_n_per_m, low: 0.0, high: 2.0}
