# expect: repeats a seed
base: base/short.yaml
seeds: [3, 3]
