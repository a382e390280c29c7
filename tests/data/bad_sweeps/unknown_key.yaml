# expect: axis: unknown key; allowed here: name, description, base
base: base/short.yaml
axis:
  - {key: uncertainty.cable.stiffness_n_per_m, values: [0.0, 1.0]}
