# expect: uncertainty.friction.coulomb_n: Input should be greater than or equal to 0
uncertainty: {friction: {coulomb_n: -1.0}}
