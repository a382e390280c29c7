# mjbench tune: the settings of dob with the best score on the train split of suite thesis
# made by: mjbench tune thesis.yaml --law dob --trials 40 --seed 0
# use it in a suite's laws: as dob@PATH (PATH relative to the suite file)
law: dob
arm: dob
settings:
  bandwidth_hz: 3.2277279844875704
  compensation_gain: 0.8271771057488336
  max_compensation_v: 7.5152221726625985
  reference_time_scale: 1.9899489826628878
score: 0.7481387024694325
default_score: 0.8717677175333014
best_trial: 33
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
  bandwidth_hz:
    low: 0.2
    high: 5.0
    log: true
    integer: false
  compensation_gain:
    low: 0.0
    high: 1.5
    log: false
    integer: false
  max_compensation_v:
    low: 0.5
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
command: mjbench tune thesis.yaml --law dob --trials 40 --seed 0
versions:
  mjbench: 0.1.0
  python: 3.11.7
  mujoco: 4.2.0
  optuna: 5.1.0
made_at: '2026-12-22T02:32:34+00:00'
