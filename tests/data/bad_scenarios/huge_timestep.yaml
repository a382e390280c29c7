# expect: physics.timestep_s: Input should be less than or equal to 0.01
physics: {timestep_s: 5.0}
