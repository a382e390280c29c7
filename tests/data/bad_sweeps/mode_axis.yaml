# expect: adaptation.mode is set by the arms
base: base/short.yaml
axes:
  - {key: adaptation.mode, values: ["off", "on"]}
