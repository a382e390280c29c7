# How much of the Sec. 2.6 result is the velocity estimate? The paper comparison at four
# derivative-filter cutoffs, first- and second-order filters (zeta 0.9), and the hardware's
# two control periods (1 ms here, 2 ms Quanser's lab default). The grid holds the default,
# Quanser's IP02 set-up filter (2nd order, 10 Hz, 1 ms), and this package's earlier default
# (1st order, 50 Hz). Adaptation off and on, 150 s each: 32 runs, about 30 s on 2 cores.
#   mjbench sweep scenarios/sweeps/velocity_filter.yaml --out runs/sweeps/velocity_filter
name: velocity_filter
description: >-
  The paper comparison with first- and second-order velocity filters at 10-100 Hz, at 1 and 2 ms control periods.
base: ../paper.yaml
duration: 150.0
method: grid
axes:
  - name: cutoff_hz
    key: sensors.velocity_filter_cutoff_hz
    values: [10.0, 20.0, 50.0, 100.0]
  - name: order
    key: sensors.velocity_filter_order
    values: [1, 2]
  - name: period_s
    key: control.period_s
    values: [0.001, 0.002]
repetitions: 1
seed: 0
arms: [adaptive_off, adaptive_on]
claims: thesis
