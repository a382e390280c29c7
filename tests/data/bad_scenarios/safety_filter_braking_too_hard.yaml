# expect: safety.filter.braking_m_s2 (100.0 m/s^2) is more than the voltage limit can brake 'agent1' at
safety: {filter: {kind: cbf, braking_m_s2: 100.0}}
