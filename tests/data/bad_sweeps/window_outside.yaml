# expect: analysis window
base: base/short.yaml
duration: 0.5
