# expect: a sweep must be a mapping
- base/short.yaml
