# expect: must be a whole multiple of physics.timestep_s
control: {period_s: 0.0025}
