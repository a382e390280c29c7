# expect: static friction is the breakaway force
base: base/short.yaml
axes:
  - {key: uncertainty.friction.coulomb_n, values: [1.0, 3.0]}
