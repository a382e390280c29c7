# expect: arms.0: Input should be
base: base/short.yaml
arms: [adaptive_maybe]
