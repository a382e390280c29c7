# expect: safety.filter.end_margin_m (0.2 m) does not fit the track
safety: {filter: {kind: cbf, end_margin_m: 0.2}}
