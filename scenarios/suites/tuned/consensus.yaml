# mjbench tune: the settings of consensus with the best score on the train split of suite thesis
# made by: mjbench tune thesis.yaml --law consensus --trials 40 --seed 0
# use it in a suite's laws: as consensus@PATH (PATH relative to the suite file)
law: consensus
arm: consensus
settings:
  position_gain_scale: 3.9869410444602056
  integral_gain_scale: 0.5068094112915011
score: 0.2925936879323239
default_score: 5.344024773319706
best_trial: 33
trials: 40
complete: 30
pruned: 10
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
  position_gain_scale:
    low: 0.25
    high: 4.0
    log: true
    integer: false
  integral_gain_scale:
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
command: mjbench tune thesis.yaml --law consensus --trials 40 --seed 0
versions:
  mjbench: 0.1.0
  python: 3.11.7
  mujoco: 4.1.0
  optuna: 5.1.0
made_at: '2026-12-18T23:31:05+00:00'
