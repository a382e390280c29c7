# A tiny suite for tests/test_learned.py's training: two 3 s train runs of the paper scenario.
name: learned_tiny
duration: {train: 3.0, test: 3.0}
seeds: {train: [0], test: [10]}
initial_angle_jitter_rad: 0.002
baseline: adaptive_off
scenarios:
  - name: tr_paper
    scenario: ../../scenarios/paper.yaml
    split: train
    set: {analysis.window_start_s: 0.5, leader.command.start_s: 0.2, leader.command.half_period_s: 0.8}
  - name: tr_friction_high
    scenario: ../../scenarios/paper.yaml
    split: train
    set: {analysis.window_start_s: 0.5, leader.command.start_s: 0.2, leader.command.half_period_s: 0.8,
          uncertainty.friction.coulomb_n: 2.0, uncertainty.friction.static_n: 2.8}
  - {name: paper, scenario: ../../scenarios/paper.yaml, set: {analysis.window_start_s: 0.5}}
laws:
  - adaptive_off
  - consensus
