# expect: platform.cartz: unknown key; allowed here: track_length_m, motor, carts
platform: {cartz: []}
