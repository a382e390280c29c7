# mjbench tune: the settings of learned with the best score on the train split of suite thesis
# made by: mjbench tune thesis.yaml --law learned --trials 40 --seed 0
# use it in a suite's laws: as learned@PATH (PATH relative to the suite file)
law: learned
arm: learned
settings:
  residual_scale: 0.9668847976144958
score: 0.2388801323306327
default_score: 0.24166969667451943
best_trial: 32
trials: 40
complete: 28
pruned: 12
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
  residual_scale:
    low: 0.0
    high: 2.0
    log: false
    integer: false
fixed_settings: {}
runs:
- tr_paper seed 0
- tr_friction_high seed 0
- tr_actuator_gain seed 0
- tr_sensor_bias seed 0
command: mjbench tune thesis.yaml --law learned --trials 40 --seed 0
versions:
  mjbench: 0.1.0
  python: 3.11.7
  mujoco: 4.2.0
  optuna: 5.1.0
made_at: '2026-12-22T02:41:33+00:00'
