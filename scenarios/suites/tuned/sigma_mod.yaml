# mjbench tune: the settings of sigma_mod with the best score on the train split of suite thesis
# made by: mjbench tune thesis.yaml --law sigma_mod --trials 40 --seed 0
# use it in a suite's laws: as sigma_mod@PATH (PATH relative to the suite file)
law: sigma_mod
arm: sigma_mod
settings:
  sigma: 0.004021749023731365
  gamma_scale: 0.643792673158224
  reference_time_scale: 1.9676329550236142
score: 0.8385071515594843
default_score: 0.9834204409363279
best_trial: 38
trials: 40
complete: 40
pruned: 0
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
  sigma:
    low: 0.001
    high: 1.0
    log: true
    integer: false
  gamma_scale:
    low: 0.1
    high: 10.0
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
command: mjbench tune thesis.yaml --law sigma_mod --trials 40 --seed 0
versions:
  mjbench: 0.1.0
  python: 3.11.7
  mujoco: 4.1.0
  optuna: 5.1.0
made_at: '2026-12-18T23:23:12+00:00'
