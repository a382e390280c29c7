# expect: axes.0.value: unknown key; allowed here: name, key, values
base: base/short.yaml
axes:
  - {key: uncertainty.cable.stiffness_n_per_m, value: [0.0, 1.0]}
