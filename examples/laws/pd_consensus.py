"""A decentralized PD law with neighbour consensus, written only against mjbench's public law API.

Each agent broadcasts its measured cart position y_i and steers towards the weighted average
r_i of what it hears (its in-neighbours' last broadcasts and, if it hears the leader, y0):

    r_i = (sum_j a_ij y_j + k_i y0) / (d_i + k_i)
    u_i = -K1 (x_i - C^T r_i) - ki * z_i,     z_i' = y_i - r_i    (an optional integral term)

K1 is the scenario's nominal state gain (Table 2.4 for the thesis carts: it keeps the pendulums
up), so the "PD" is the position and velocity part of that state feedback; ``integral_gain``
(V per m s, default 0: a pure PD) adds an integrator on the consensus error.

``tunables`` declares what a hyperparameter search may change (``mjbench laws --tunables``):
the integral gain in [-40, 0] V/(m s), linear (negative like Table 2.4's K2 of the pendulum
carts; 0, the default, is the pure PD).

It is written in the fast form (docs/laws.md, "Writing a fast law"): ``vectorized = True``, so
``step`` gets the readings of R runs at once, ``inputs.measurement`` (R, n),
``inputs.neighbour_messages`` (R, n_in), ``inputs.leader_message`` (R,) or None, and returns
(R,) arrays; suites, sweeps and ``mjbench tune`` step its runs in lockstep at near-compiled
speed, and ``mjbench run`` calls it with R = 1. Only elementwise numpy and sums over the last
axis: row r of the outputs depends on row r of the inputs alone (the row rule).

Run it:

    mjbench run scenarios/paper.yaml --plugin examples/laws/pd_consensus.py --set controller.law=pd_consensus
    mjbench compare scenarios/paper.yaml --plugin examples/laws/pd_consensus.py \\
        --arms adaptive_off,adaptive_on,pd_consensus,pd_consensus:integral_gain=-20
"""

import math

import numpy as np

from mjbench.laws import Command, Law, LogField, Tunable


class PDConsensus(Law):
    name = "pd_consensus"
    summary = "example: decentralized PD towards the neighbours' average position (examples/laws/pd_consensus.py)"
    fields = (LogField("r_m", "m", "consensus target r_i"), LogField("z", "m s", "integral of y_i - r_i"))
    tunables = (Tunable("integral_gain", -40.0, 0.0, description="gain ki of the consensus integrator (V per m s)"),)
    vectorized = True  # step() serves R runs at once

    def __init__(self, integral_gain: float = 0.0):
        if not math.isfinite(integral_gain):
            raise ValueError("integral_gain must be a finite number (V per m s)")
        self.integral_gain = float(integral_gain)

    def setup(self, context):
        self.context = context
        self.k = np.asarray(context.K1, dtype=float).reshape(-1)  # (n,) V per state unit
        self.c = np.asarray(context.C, dtype=float).reshape(-1)   # (n,) picks the cart position
        self.weights = np.asarray(context.in_weights, dtype=float)  # (n_in,) a_ij
        self.total = float(np.sum(self.weights)) + context.leader_gain
        self.dt = context.period_s
        self.r = 0.0  # become (R,) arrays at the first step
        self.z = 0.0

    def step(self, inputs):
        acc = (self.weights * inputs.neighbour_messages).sum(axis=-1)  # (R,)
        if inputs.leader_message is not None:
            acc = acc + inputs.leader_message
        r = acc / self.total
        x = inputs.measurement  # (R, n)
        y = (self.c * x).sum(axis=-1)
        u = -(self.k * (x - self.c * r[:, None])).sum(axis=-1) - self.integral_gain * self.z
        self.z = self.z + self.dt * (y - r)
        self.r = r
        return Command(u, y, r)

    def log(self):
        return {"r_m": self.r, "z": self.z}
