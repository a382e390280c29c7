# expect: the seed is set by seed / seeds
base: base/short.yaml
overrides: [seed=4]
