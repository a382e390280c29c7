# Adverse condition: agent 1's amplifier saturates at 1 V
# The paper experiment for 150 s with one fault active from 40 s to 110 s.
# The cap comes from agent 1's voltage on the default (2nd-order 10 Hz) velocity filter, fault
# free, adaptation off, over [40, 100] s: |u| median 0.68 V, 90th percentile 1.29 V, 95th 1.42 V,
# max 2.12 V, so 1 V clips its peaks. Agent 1's pendulum then falls 1.1-2.6 s after
# the cap starts (docs/adverse.md). The former 4 V cap never acted on this default; a cap of
# 1.15-1.35 V is a lottery (a 1e-9 m change of the initial position decides whether the
# pendulum falls at the 80 s switch), and 1.4 V changes RMS(y - y_r) by only 3 %.
base: ../paper.yaml
name: adverse_actuator_saturation
description: "agent 1's amplifier saturates at 1 V"
duration: 150.0
faults:
  - {kind: actuator_saturation, agent: agent1, limit_v: 1.0, start_s: 40.0, end_s: 110.0}
