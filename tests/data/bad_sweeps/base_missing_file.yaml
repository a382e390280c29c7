# expect: scenario file not found
base: base/nope.yaml
