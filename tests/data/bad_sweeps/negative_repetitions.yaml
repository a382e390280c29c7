# expect: repetitions: Input should be greater than or equal to 1
base: base/short.yaml
repetitions: -2
