# The benchmark suite: every built-in law on the three-cart platform, tuned on a train split and
# reported on a held-out test split (docs/laws.md, README "Leaderboard").
#   mjbench suite suites/thesis --out runs/suites/thesis                    # the test split, default settings
#   mjbench tune suites/thesis --law LAW --trials 40 --seed 0 --out runs/tune/thesis/LAW   # the train split
# A test run is 150 s (one + and one - swing of the leader's square wave), a train run 80 s (the
# 10 s start and the + swing: what keeps tuning every law within the hour). A seed sets the
# random faults' streams and each pendulum's start angle (+/- 2 mrad, about 1.3 encoder counts,
# which the encoders then read as zero, as a hand-held start-up would).
# Train: 4 scenarios x seed 0 (4 runs a trial). Test: 7 scenarios and 4 plants drawn near the
# paper's x seeds 10-14: other seeds, a longer horizon, half the friction, four fault kinds tuning
# never saw (dead zone, link delay, link cut, encoder noise), and plants with other friction,
# cable and encoder noise. Masses are not drawn: they enter the
# design model (docs/platform.md), so a changed mass is a different nominal plant, not an uncertainty.
name: thesis
description: >-
  Table 2.1 with adaptation off and on, sigma- and e-modification, friction compensation,
  consensus, a distributed LQI, a disturbance observer, super-twisting sliding mode, L1 adaptive
  control, a learned residual policy and a centralized LQR, on the three-cart platform under friction and faults;
  a train split for tuning and a held-out test split.
duration: {train: 80.0, test: 150.0}
seeds: {train: [0], test: [10, 11, 12, 13, 14]}
initial_angle_jitter_rad: 0.002
baseline: adaptive_off
scenarios:
  - {name: tr_paper, scenario: ../paper.yaml, split: train, description: "the paper experiment"}
  - name: tr_friction_high
    scenario: ../paper.yaml
    split: train
    set: {uncertainty.friction.coulomb_n: 2.0, uncertainty.friction.static_n: 2.8}
    description: "twice the paper's friction"
  - {name: tr_actuator_gain, scenario: ../adverse/actuator_gain.yaml, split: train}
  - {name: tr_sensor_bias, scenario: ../adverse/sensor_bias.yaml, split: train}
  - {name: paper, scenario: ../paper.yaml, description: "the paper experiment, Coulomb 1 N, static 1.4 N"}
  - name: friction_low
    scenario: ../paper.yaml
    set: {uncertainty.friction.coulomb_n: 0.5, uncertainty.friction.static_n: 0.7}
    description: "half the paper's friction"
  - name: friction_high
    scenario: ../paper.yaml
    set: {uncertainty.friction.coulomb_n: 2.0, uncertainty.friction.static_n: 2.8}
    description: "twice the paper's friction"
  - {name: actuator_deadzone, scenario: ../adverse/actuator_deadzone.yaml}
  - {name: link_delay, scenario: ../adverse/link_delay.yaml}
  - {name: link_cut, scenario: ../adverse/link_cut.yaml}
  - {name: sensor_noise, scenario: ../adverse/sensor_noise.yaml}
  - name: plants
    scenario: ../adverse/sensor_noise.yaml
    description: "4 plants drawn near the paper's: friction, cable and agent 3's encoder noise"
    variants:
      count: 4
      seed: 7
      ranges:
        uncertainty.friction.coulomb_n: [0.6, 1.6]
        uncertainty.friction.static_n: [1.7, 2.4]
        uncertainty.cable.stiffness_n_per_m: [0.2, 1.0]
        uncertainty.cable.damping_n_s_per_m: [0.1, 0.4]
        faults.0.std: [0.003, 0.02]
laws:
  - adaptive_off
  - adaptive_on
  - sigma_mod
  - e_mod
  - friction_comp
  - consensus
  - lqi
  - dob
  - super_twisting
  - l1_adaptive
  - learned
  - lqr_centralized
