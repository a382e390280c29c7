# expect: points outside
base: ../outside/elsewhere.yaml
