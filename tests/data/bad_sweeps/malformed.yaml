# expect: malformed YAML at line
base: base/short.yaml
axes: [

