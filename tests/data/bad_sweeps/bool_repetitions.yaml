# expect: repetitions: Input should be a valid integer
base: base/short.yaml
repetitions: true
