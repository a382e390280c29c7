# expect: points outside
base: ../../../scenarios/paper.yaml
