# expect: seed: Input should be a valid integer
seed: true
