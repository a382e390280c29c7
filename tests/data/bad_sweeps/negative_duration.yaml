# expect: duration: Input should be greater than 0
base: base/short.yaml
duration: -5
