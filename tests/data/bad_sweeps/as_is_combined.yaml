# expect: cannot be combined with other arms
base: base/short.yaml
arms: [as_is, adaptive_on]
