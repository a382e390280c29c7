# Every law behind the CBF safety filter (docs/safety.md), against the same runs without it:
#   mjbench suite suites/safety --out runs/suites/safety
# The leaderboard gets the filter's columns (time active, integral of |du|) for the filtered
# scenarios. paper_tight leaves each cart 3 cm of room to the end stops and to its neighbours,
# so the filter acts on every law; stuck is agent 2's frozen encoder (adverse/sensor_stuck) and
# stuck_filtered the same behind the filter (adverse/safety_filter).
name: safety
description: >-
  The built-in laws with and without the CBF safety filter: the paper experiment with tight
  margins, and agent 2's frozen encoder with and without the filter.
duration: 150.0
seeds: [0]
baseline: adaptive_off
scenarios:
  - {name: paper, scenario: ../paper.yaml, description: "the paper experiment, no filter"}
  - name: paper_tight
    scenario: ../paper.yaml
    set:
      safety.filter.kind: cbf
      safety.filter.end_margin_m: 0.13
      safety.filter.spacing_m: 0.17
      safety.filter.range_sensor: {}
    description: "the paper experiment behind the filter, 3 cm of room to the stops and the neighbours"
  - {name: stuck, scenario: ../adverse/sensor_stuck.yaml, description: "agent 2's encoder freezes, no filter"}
  - {name: stuck_filtered, scenario: ../adverse/safety_filter.yaml, description: "the same behind the filter"}
laws:
  - adaptive_off
  - adaptive_on
  - sigma_mod
  - consensus
  - lqi
  - super_twisting
