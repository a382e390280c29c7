# expect: cannot be swept here
base: base/short.yaml
axes:
  - {key: seed, values: [0, 1]}
