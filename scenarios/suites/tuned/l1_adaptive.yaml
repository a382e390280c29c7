# mjbench tune: the settings of l1_adaptive with the best score on the train split of suite thesis
# made by: mjbench tune thesis.yaml --law l1_adaptive --trials 40 --seed 0
# use it in a suite's laws: as l1_adaptive@PATH (PATH relative to the suite file)
law: l1_adaptive
arm: l1_adaptive
settings:
  adaptation_gain: 7836.475965111082
  filter_bandwidth_hz: 57.28934975263201
  theta_max_scale: 0.8890612127420523
score: 0.8639549719697523
default_score: 0.8651041345254215
best_trial: 30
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
  adaptation_gain:
    low: 1000.0
    high: 100000.0
    log: true
    integer: false
  filter_bandwidth_hz:
    low: 20.0
    high: 100.0
    log: true
    integer: false
  theta_max_scale:
    low: 0.5
    high: 1.5
    log: true
    integer: false
fixed_settings: {}
runs:
- tr_paper seed 0
- tr_friction_high seed 0
- tr_actuator_gain seed 0
- tr_sensor_bias seed 0
command: mjbench tune thesis.yaml --law l1_adaptive --trials 40 --seed 0
versions:
  mjbench: 0.1.0
  python: 3.11.7
  mujoco: 4.2.0
  optuna: 5.1.0
made_at: '2026-12-22T02:40:01+00:00'
