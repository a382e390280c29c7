# mjbench tune: the settings of super_twisting with the best score on the train split of suite thesis
# made by: mjbench tune thesis.yaml --law super_twisting --trials 40 --seed 0
# use it in a suite's laws: as super_twisting@PATH (PATH relative to the suite file)
law: super_twisting
arm: super_twisting
settings:
  force_rate_bound_n_per_s: 75.7752501197655
  integral_margin: 1.2644330806431365
  proportional_margin: 4.563886411502841
  reference_time_scale: 1.9408886400499974
score: 0.8116001152090387
default_score: 0.9511451602706198
best_trial: 36
trials: 40
complete: 37
pruned: 3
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
  force_rate_bound_n_per_s:
    low: 1.0
    high: 100.0
    log: true
    integer: false
  integral_margin:
    low: 1.2
    high: 10.0
    log: true
    integer: false
  proportional_margin:
    low: 1.0
    high: 5.0
    log: true
    integer: false
  reference_time_scale:
    low: 0.5
    high: 2.0
    log: true
    integer: false
fixed_settings: {}
runs:
- tr_paper seed 0
- tr_friction_high seed 0
- tr_actuator_gain seed 0
- tr_sensor_bias seed 0
command: mjbench tune thesis.yaml --law super_twisting --trials 40 --seed 0
versions:
  mjbench: 0.1.0
  python: 3.11.7
  mujoco: 4.2.0
  optuna: 5.1.0
made_at: '2026-12-22T02:34:15+00:00'
