# expect: safety.filter.class_k_gain_per_s: Input should be greater than 0
safety: {filter: {kind: cbf, class_k_gain_per_s: -1.0}}
