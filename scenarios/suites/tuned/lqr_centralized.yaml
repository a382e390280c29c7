# mjbench tune: the settings of lqr_centralized with the best score on the train split of suite thesis
# made by: mjbench tune thesis.yaml --law lqr_centralized --trials 40 --seed 0
# use it in a suite's laws: as lqr_centralized@PATH (PATH relative to the suite file)
law: lqr_centralized
arm: lqr_centralized
settings:
  max_position_m: 0.008679249431102098
  max_angle_rad: 0.024590105539447658
  max_velocity_m_s: 0.3678495358361016
  max_angular_rate_rad_s: 3.5199836492050576
  max_integral_m_s: 0.008496125397593573
  max_formation_m: 0.03703135518089749
  max_voltage_v: 3.5070804928165695
score: 0.12362091701052012
default_score: 0.4807842752414196
best_trial: 36
trials: 40
complete: 33
pruned: 7
failed: 0
split: train
suite: thesis
baseline: adaptive_off
objective: mean over runs of score_r; score_r = 10 if the run failed (pendulum limit, end stop, cart contact or an incomplete
  run), else the mean over agents of RMS(y_i - y0) / the baseline's on the same scenario and seed (lower is better; the baseline
  scores 1)
pruning: 'a trial stops once the lower bound of its final score, (sum of its run scores so far) / (number of runs), exceeds
  the best score of the trials finished before its batch began: it can no longer win'
seed: 0
batch: 4
sampler: optuna TPESampler (constant_liar), seeded per batch; trial 0 = the law's defaults
space:
  max_position_m:
    low: 0.0075
    high: 0.12
    log: true
    integer: false
  max_angle_rad:
    low: 0.005
    high: 0.08
    log: true
    integer: false
  max_velocity_m_s:
    low: 0.075
    high: 1.2
    log: true
    integer: false
  max_angular_rate_rad_s:
    low: 0.25
    high: 4.0
    log: true
    integer: false
  max_integral_m_s:
    low: 0.0075
    high: 0.12
    log: true
    integer: false
  max_formation_m:
    low: 0.0075
    high: 0.12
    log: true
    integer: false
  max_voltage_v:
    low: 0.25
    high: 4.0
    log: true
    integer: false
fixed_settings: {}
runs:
- tr_paper seed 0
- tr_friction_high seed 0
- tr_actuator_gain seed 0
- tr_sensor_bias seed 0
command: mjbench tune thesis.yaml --law lqr_centralized --trials 40 --seed 0
versions:
  mjbench: 0.1.0
  python: 3.11.7
  mujoco: 4.1.0
  optuna: 5.1.0
made_at: '2026-12-18T23:33:35+00:00'
