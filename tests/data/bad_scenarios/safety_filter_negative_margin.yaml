# expect: safety.filter.end_margin_m: Input should be greater than or equal to 0
safety: {filter: {kind: cbf, end_margin_m: -0.01}}
