# mjbench tune: the settings of friction_comp with the best score on the train split of suite thesis
# made by: mjbench tune thesis.yaml --law friction_comp --trials 40 --seed 0
# use it in a suite's laws: as friction_comp@PATH (PATH relative to the suite file)
law: friction_comp
arm: friction_comp
settings:
  coulomb_guess_n: 1.7217450102544203
  smoothing_velocity_m_s: 0.0027919109982266765
  reference_time_scale: 1.9593955630244566
score: 0.7692146007340571
default_score: 0.907974153002572
best_trial: 23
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
  coulomb_guess_n:
    low: 0.0
    high: 3.0
    log: false
    integer: false
  smoothing_velocity_m_s:
    low: 0.001
    high: 0.1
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
command: mjbench tune thesis.yaml --law friction_comp --trials 40 --seed 0
versions:
  mjbench: 0.1.0
  python: 3.11.7
  mujoco: 4.1.0
  optuna: 5.1.0
made_at: '2026-12-18T23:28:27+00:00'
