# expect: axes.0.low: Input should be a finite number
base: base/short.yaml
method: random
samples: 4
axes:
  - {key: uncertainty.cable.stiffness_n_per_m, low: .nan, high: 2.0}
