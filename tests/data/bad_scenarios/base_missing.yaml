# expect: scenario file not found
base: no_such_base.yaml
