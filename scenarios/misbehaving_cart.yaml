# Chapter 3's question asked of the real carts: one misbehaving agent in the network.
# Agent 2 misbehaves from 20 s on: its amplifier adds a 1 V disturbance (the w of eq. 3.1)
# and it sends agent 3 a reference output 3 cm off (false data). Agent 1, the one that hears
# the leader, plays the driver. What deviates, by how much, and where? (docs/adverse.md)
base: paper.yaml
name: misbehaving_cart
description: "agent 2 misbehaves from 20 s: +1 V disturbance on its motor and a reference output 3 cm off sent to agent 3"
duration: 150.0
adaptation: {mode: "off"}
faults:
  - {kind: actuator_bias, agent: agent2, volts: 1.0, start_s: 20.0}
  - {kind: false_reference, agent: agent2, offset_m: 0.03, start_s: 20.0}
