# A valid short base scenario for the broken sweeps beside it (3 s, metrics after 1 s).
name: short
duration: 3.0
analysis:
  window_start_s: 1.0
