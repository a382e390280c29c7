# The paper experiment on a cyclic graph: every cycle adds a slow consensus mode (-0.077 1/s).
# Agent 1: cart + long pendulum; agent 2: bare cart; agent 3: cart + medium pendulum.
# Friction and cable values are not published for the IP02: the defaults below are
# chosen for an IP02-like cart (docs/platform.md) and swept in the tests.
name: paper_ring
description: >-
  Three Quanser IP02 carts on one 102 cm track following a leader over a directed graph,
  with Coulomb + stick-slip friction and cable drag as the unmodeled uncertainty.
duration: 500.0
seed: 0
physics:
  timestep_s: 0.001
  integrator: implicitfast
  gravity_m_s2: 9.79
control:
  period_s: 0.001
platform:
  track_length_m: 1.02
  carts:
    - {name: agent1, position_m: -0.30, pendulum: long}
    - {name: agent2, position_m: 0.0, pendulum: none}
    - {name: agent3, position_m: 0.30, pendulum: medium}
uncertainty:
  enabled: true
  friction:                      # cart side, simulated with dcmotor's LuGre model
    coulomb_n: 1.0               # kinetic (Coulomb) friction
    static_n: 1.4                # breakaway (static) friction
    stribeck_velocity_m_s: 0.01  # decay speed from static to kinetic
    bristle_stiffness_n_per_m: 1.0e5
  cable:                         # umbilical cable from each cart to the amplifier behind the track centre
    stiffness_n_per_m: 0.5
    damping_n_s_per_m: 0.2
    dry_friction_n: 0.1
    neutral_position_m: 0.0
sensors:
  ideal: false
  cart_encoder_m_per_count: 22.7485e-6
  pendulum_encoder_rad_per_count: 1.5339807878856412e-3   # 2 pi / 4096
  # Quanser's IP02 set-up scripts (SETUP_IP02_SIP): H(s) = wc^2 s / (s^2 + 2 zeta wc s + wc^2),
  # wc = 2 pi 10 rad/s, zeta = 0.9, on every encoder (docs/platform.md, Sensors)
  velocity_filter_order: 2
  velocity_filter_cutoff_hz: 10.0
  velocity_filter_damping: 0.9
graph:
  preset: ring                   # leader -> agent1 -> agent2 -> agent3 -> agent1: rho(FA) = 0.794
leader:
  time_constant_s: 1.0           # y0' = -y0 + c(t), eq. 2.25
  command: {kind: square, amplitude_m: 0.10, half_period_s: 70.0, start_s: 10.0}
controller:
  gains: thesis                  # Table 2.4 by pendulum kind
  w_max: 2.0
  projection_epsilon: 0.01
adaptation:
  mode: switch                   # the thesis switched the adaptive part on by hand
  switch_time_s: 10.0            # at the end of the 10 s initialisation
analysis:
  window_start_s: 10.0
outputs:
  record_period_s: 0.01
