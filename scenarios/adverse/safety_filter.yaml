# Adverse condition behind a supervisor: agent 2's cart encoder freezes (as sensor_stuck.yaml,
# from 40 s to 110 s) and every agent's law runs behind the CBF safety filter (docs/safety.md):
# 2 cm from the end stops, 3 cm between adjacent carts, measured by the track's range sensor.
base: sensor_stuck.yaml
name: adverse_safety_filter
description: "agent 2's cart encoder freezes; every law behind the CBF safety filter"
safety:
  filter:
    kind: cbf
    end_margin_m: 0.02
    spacing_m: 0.03
    class_k_gain_per_s: 10.0
    braking_m_s2: 2.0
    range_sensor: {resolution_m: 1.0e-4, noise_std_m: 0.0, rate_filter_cutoff_hz: 10.0}
