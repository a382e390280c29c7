# expect: more than 20000
base: base/short.yaml
axes:
  - {key: uncertainty.cable.stiffness_n_per_m, values: [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9]}
  - {key: uncertainty.cable.damping_n_s_per_m, values: [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9]}
  - {key: uncertainty.cable.dry_friction_n, values: [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9]}
  - {key: uncertainty.friction.coulomb_n, values: [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0]}
  - {key: uncertainty.friction.static_n, values: [1.1, 1.2, 1.3, 1.4, 1.5, 1.6, 1.7, 1.8, 1.9, 2.0]}
