"""The simplest distributed baseline: state feedback towards the neighbours' average output.

Each agent broadcasts its measured output y_i = C x_i (m) and tracks the weighted average of
what it receives (leader-follower consensus with integral action, e.g. Ren and Beard,
*Distributed Consensus in Multi-vehicle Cooperative Control*, 2008, Ch. 3 with a tracking
servo; the gains are the scenario's nominal K1, K2 of eq. 2.17):

    r_i  = (sum_j a_ij y_j + k_i y0) / (d_i + k_i)          (the target, m)
    u_i  = -K1 (x_i - C^T r_i) - K2 z_i                      (V)
    z_i+ = z_i + T (y_i - r_i)                               (forward Euler, m s)

No reference model, no adaptation. The y_j received at period k are the neighbours'
measurements of period k - 1 (a message is delivered one period after it is sent).

Settings (tunable): ``position_gain_scale`` k_p and ``integral_gain_scale`` k_i multiply the
scenario's gains, K1 -> k_p K1 (and so the feedforward K1 C^T) and K2 -> k_i K2; both default
to 1.0 (the nominal gains, the law as before).
"""

from __future__ import annotations

import numpy as np

from mjbench.control.ordered import dot
from mjbench.laws.api import AgentContext, Command, Inputs, Law, LogField, Tunable
from mjbench.laws.thesis import positive_scale


def neighbour_average(messages, weights, leader, k_i: int) -> float:
    """r_i = (sum_j a_ij m_j + k_i y0) / (d_i + k_i) (m)."""
    total = float(np.sum(np.asarray(weights, dtype=float))) + k_i
    acc = 0.0
    for a, m in zip(weights, messages):
        acc += float(a) * float(m)
    if k_i:
        acc += float(leader)
    return acc / total


class ConsensusLaw(Law):
    """Leader-follower consensus with integral action (module docstring).

    Settings:
        position_gain_scale: multiplies K1 (default 1.0).
        integral_gain_scale: multiplies K2 (default 1.0).
    """

    name = "consensus"
    summary = "consensus: u = -K1 (x - C' r) - K2 z towards the neighbours' average broadcast output r"
    fields = (
        LogField("z", "m s", "integrator of y_i - r_i"),
        LogField("r_m", "m", "target r_i: weighted average of the received outputs (and y0)"),
    )
    tunables = (
        Tunable("position_gain_scale", 0.25, 4.0, log=True, description="multiplies the state gain K1 and so K1 C^T (-)"),
        Tunable("integral_gain_scale", 0.25, 4.0, log=True, description="multiplies the integrator gain K2 (-)"),
    )

    def __init__(self, position_gain_scale: float = 1.0, integral_gain_scale: float = 1.0):
        self.position_gain_scale = positive_scale("position_gain_scale", position_gain_scale)
        self.integral_gain_scale = positive_scale("integral_gain_scale", integral_gain_scale)
        self._settings = {"position_gain_scale": self.position_gain_scale,
                          "integral_gain_scale": self.integral_gain_scale}

    def setup(self, context: AgentContext) -> None:
        self.context = context
        # the compiled kernel reads these three (mjbench/fast/layout.py): scaled here, it stays exact
        self.K1 = self.position_gain_scale * np.asarray(context.K1, dtype=float).reshape(-1)
        self.K2 = self.integral_gain_scale * float(np.asarray(context.K2).reshape(()))
        self.C = np.asarray(context.C, dtype=float).reshape(-1)
        self.feedforward = float(self.K1 @ self.C)  # K1 C^T
        self.z = 0.0
        self.r = 0.0

    def control(self, x, messages, leader) -> tuple[float, float, float]:
        """(u (V), y (m), r (m)) from the readings x (n,), the in-neighbours' messages and y0 (None if
        not heard), with z as it is: u = -K1 x + K1 C^T r - K2 z. Nothing advances (:meth:`advance`)."""
        c = self.context
        r = neighbour_average(messages, c.in_weights, leader, c.leader_gain)
        y = dot(self.C, x)
        u = -dot(self.K1, x) + self.feedforward * r - self.K2 * self.z
        return u, y, r

    def advance(self, y: float, r: float) -> None:
        """z+ = z + T (y - r) (forward Euler); keeps r."""
        c = self.context
        self.z = self.z + c.period_s * (y - r)
        self.r = r

    def step(self, inputs: Inputs) -> Command:
        u, y, r = self.control(inputs.measurement, inputs.neighbour_messages, inputs.leader_message)
        self.advance(y, r)
        return Command(u, y, r)

    def log(self) -> dict:
        return {"z": self.z, "r_m": self.r}
