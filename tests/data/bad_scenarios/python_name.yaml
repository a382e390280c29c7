# expect: malformed YAML
seed: !!python/name:os.system
