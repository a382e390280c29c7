# expect: needs the distance between adjacent carts, which this plant has no sensor for
safety: {filter: {kind: cbf, spacing_m: 0.03}}
