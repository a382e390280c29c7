# expect: must have the same length
base: base/short.yaml
axes:
  - keys:
      uncertainty.friction.coulomb_n: [0.5, 1.0, 1.5]
      uncertainty.friction.static_n: [0.7, 1.4]
