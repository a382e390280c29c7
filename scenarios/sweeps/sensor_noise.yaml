# How much encoder noise does the adaptive part tolerate? White noise on agent 3's pendulum
# encoder (scenarios/adverse/sensor_noise.yaml, from 40 to 110 s) at 0.5 to 4 mrad (one
# encoder count is 1.53 mrad), three noise seeds each, adaptation off and on: 30 runs of
# 150 s, all with the compiled controller (faults included) and batched.
#   mjbench sweep scenarios/sweeps/sensor_noise.yaml --out runs/sweeps/sensor_noise
name: sensor_noise
description: >-
  The sensor-noise scenario at noise standard deviations from 0.5 to 4 mrad, three seeds.
base: ../adverse/sensor_noise.yaml
duration: 150.0
method: grid
axes:
  - name: noise_std_rad
    key: faults.0.std
    values: [0.0005, 0.001, 0.002, 0.003, 0.004]
repetitions: 3
seed: 0
arms: [adaptive_off, adaptive_on]
claims: thesis
