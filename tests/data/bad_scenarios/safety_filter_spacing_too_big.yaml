# expect: safety.filter.spacing_m (0.25 m) does not fit the track
safety: {filter: {kind: cbf, spacing_m: 0.25, range_sensor: {}}}
