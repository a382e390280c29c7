# expect: overlap
platform: {carts: [{name: a, position_m: 0.0}, {name: b, position_m: 0.05}]}
