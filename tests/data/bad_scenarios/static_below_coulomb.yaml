# expect: must be >= coulomb_n
uncertainty: {friction: {coulomb_n: 1.0, static_n: 0.5}}
