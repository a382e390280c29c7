# expect: malformed YAML
base: base/short.yaml
duration: !!python/object/apply:os.system ["echo pwned"]
