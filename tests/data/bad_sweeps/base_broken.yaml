# expect: base scenario
base: base/../python_object.yaml
