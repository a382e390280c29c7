# expect: malformed YAML
duration: !!python/object/apply:os.system ["echo pwned"]
