# expect: malformed YAML
base: !!python/name:os.system
