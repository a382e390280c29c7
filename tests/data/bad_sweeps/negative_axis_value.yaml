# expect: point 1 (uncertainty.cable.stiffness_n_per_m=-1.0): uncertainty.cable.stiffness_n_per_m: Input should be greater than or equal to 0
base: base/short.yaml
axes:
  - {key: uncertainty.cable.stiffness_n_per_m, values: [0.5, -1.0]}
