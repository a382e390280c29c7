# expect: duration: Input should be a valid number
base: base/short.yaml
duration: "3"
