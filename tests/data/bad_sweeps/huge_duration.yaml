# expect: duration: Input should be less than or equal to 1000000
base: base/short.yaml
duration: 1e9
