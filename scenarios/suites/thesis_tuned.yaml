# The thesis suite with every built-in law twice: at its defaults and with the settings that
# mjbench tune found on the train split, each with the same budget and seed:
#   for LAW in adaptive_on sigma_mod e_mod friction_comp consensus lqi dob super_twisting l1_adaptive learned \
#            lqr_centralized; do
#     mjbench tune suites/thesis --law $LAW --trials 40 --seed 0 --jobs 2 --out runs/tune/thesis/$LAW
#     cp runs/tune/thesis/$LAW/tuned.yaml scenarios/suites/tuned/$LAW.yaml
#   done
#   mjbench suite suites/thesis_tuned --out runs/suites/thesis_tuned       # the held-out test split
# The baseline (Table 2.1 without adaptation, adaptive_off) is not tuned: it is what every ratio
# is taken against. docs/laws.md ("Tuning") has the objective, the pruning rule and the splits.
base: thesis.yaml
name: thesis_tuned
description: >-
  The thesis suite, every built-in law at its defaults and tuned (40 trials, seed 0) on the
  train split, reported on the held-out test split.
laws:
  - adaptive_off
  - adaptive_on
  - adaptive_on@tuned/adaptive_on.yaml
  - sigma_mod
  - sigma_mod@tuned/sigma_mod.yaml
  - e_mod
  - e_mod@tuned/e_mod.yaml
  - friction_comp
  - friction_comp@tuned/friction_comp.yaml
  - consensus
  - consensus@tuned/consensus.yaml
  - lqi
  - lqi@tuned/lqi.yaml
  - dob
  - dob@tuned/dob.yaml
  - super_twisting
  - super_twisting@tuned/super_twisting.yaml
  - l1_adaptive
  - l1_adaptive@tuned/l1_adaptive.yaml
  - learned
  - learned@tuned/learned.yaml
  - lqr_centralized
  - lqr_centralized@tuned/lqr_centralized.yaml
