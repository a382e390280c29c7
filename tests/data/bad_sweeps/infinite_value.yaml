# expect: values must be finite
base: base/short.yaml
axes:
  - {key: uncertainty.cable.stiffness_n_per_m, values: [0.5, .inf]}
