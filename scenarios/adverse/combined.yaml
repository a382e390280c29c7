# Several adverse conditions at once: a noisy pendulum encoder, a weak motor, a lossy link,
# and the run stops cleanly if a pendulum passes 20 degrees.
base: ../paper.yaml
name: adverse_combined
description: "noise on agent 1's pendulum encoder, agent 3's motor at 60 %, 50 % loss on agent2 -> agent3"
duration: 150.0
faults:
  - {kind: sensor_noise, agent: agent1, channel: angle, std: 0.001, start_s: 30.0, end_s: 120.0}
  - {kind: actuator_gain, agent: agent3, gain: 0.6, start_s: 50.0}
  - {kind: link_loss, sender: agent2, receiver: agent3, probability: 0.5, start_s: 60.0, end_s: 100.0}
safety:
  on_failure: stop
