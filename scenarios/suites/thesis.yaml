# The benchmark suite: every built-in law on the paper experiment, three friction levels,
# four fault kinds and sensor noise, three seeds (docs/laws.md, README "Leaderboard").
#   mjbench suite scenarios/suites/thesis.yaml --out runs/suites/thesis
# Each run is 150 s (one + and one - swing of the leader's square wave). A seed sets the
# random faults' streams and each pendulum's start angle (+/- 2 mrad, about 1.3 encoder counts,
# which the encoders then read as zero, as a hand-held start-up would).
name: thesis
description: >-
  Table 2.1 with adaptation off and on, sigma- and e-modification, friction compensation,
  consensus and a centralized LQR, on the three-cart platform under friction and faults.
duration: 150.0
seeds: [0, 1, 2]
initial_angle_jitter_rad: 0.002
baseline: adaptive_off
scenarios:
  - {name: paper, scenario: ../paper.yaml, description: "the paper experiment, Coulomb 1 N, static 1.4 N"}
  - name: friction_low
    scenario: ../paper.yaml
    set: {uncertainty.friction.coulomb_n: 0.5, uncertainty.friction.static_n: 0.7}
    description: "half the paper's friction"
  - name: friction_high
    scenario: ../paper.yaml
    set: {uncertainty.friction.coulomb_n: 2.0, uncertainty.friction.static_n: 2.8}
    description: "twice the paper's friction"
  - {name: sensor_bias, scenario: ../adverse/sensor_bias.yaml}
  - {name: actuator_deadzone, scenario: ../adverse/actuator_deadzone.yaml}
  - {name: actuator_gain, scenario: ../adverse/actuator_gain.yaml}
  - {name: link_delay, scenario: ../adverse/link_delay.yaml}
  - {name: sensor_noise, scenario: ../adverse/sensor_noise.yaml}
laws:
  - adaptive_off
  - adaptive_on
  - sigma_mod
  - e_mod
  - friction_comp
  - consensus
  - lqr_centralized
