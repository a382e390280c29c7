# expect: log: true needs low > 0
base: base/short.yaml
method: lhs
samples: 4
axes:
  - {key: uncertainty.cable.stiffness_n_per_m, low: 0.0, high: 2.0, log: true}
