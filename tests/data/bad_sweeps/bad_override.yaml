# expect: overrides: --set 'duration': expected key.path=value
base: base/short.yaml
overrides: [duration]
