# expect: uncertainty.friction.colomb_n: unknown key; allowed here: coulomb_n
base: base/short.yaml
axes:
  - {key: uncertainty.friction.colomb_n, values: [0.5, 1.0]}
