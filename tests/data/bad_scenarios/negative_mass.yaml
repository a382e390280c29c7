# expect: platform.carts.0.mass_kg: Input should be greater than 0
platform: {carts: [{name: a, position_m: 0, mass_kg: -0.5}]}
