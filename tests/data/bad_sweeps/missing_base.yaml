# expect: base: required key is missing
axes:
  - {key: uncertainty.cable.stiffness_n_per_m, values: [0.0, 1.0]}
