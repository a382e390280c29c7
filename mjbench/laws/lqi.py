"""Distributed LQI: each agent's own discrete LQR with integral action, towards its neighbours.

Each agent designs, on its **own nominal model** only (A_i, B_i, C_i of eq. 2.21-2.24, never the
true plant), a discrete linear-quadratic regulator with integral action (LQI) at the control
period T, and runs it as a tracking servo on the same target as the consensus baseline:

    x_i+ = A_d x_i + B_d u_i,   z_i+ = z_i + T (y_i - r_i)     (exact zero-order hold of eq. 2.21)
    r_i  = (sum_j a_ij y_j + k_i y0) / (d_i + k_i)             (its in-neighbours' broadcasts, m)
    u_i  = -K_x (x_i - C^T r_i) - K_z z_i                      (V)

with [K_x, K_z] = (R + G' S G)^-1 G' S F from the discrete algebraic Riccati equation of the
augmented pair F = [[A_d, 0], [T C, 1]], G = [B_d; 0] (scipy's ``solve_discrete_are``), and
Bryson's rule for the weights (Bryson and Ho, *Applied Optimal Control*, 1975, Sec. 5.4; the
LQI servo: e.g. Franklin, Powell and Workman, *Digital Control of Dynamic Systems*, 3rd ed.,
1998, Sec. 9.5): Q = diag(1/x_max^2, 1/theta_max^2, 1/xdot_max^2, 1/thetadot_max^2, 1/z_max^2)
over the agent's own states (a bare cart has x and xdot only), R = 1/u_max^2.

**What it broadcasts:** its measured output y_i (m), as the consensus law does, so a follower
tracks where its neighbours are, not where they are told to be. It is the consensus law's
structure with the thesis' nominal gains K1, K2 replaced by LQI gains designed per agent, and
the compiled kernel runs it as the consensus law kind, bit for bit (it sets the same K1, K2 and
K1 C^T the kernel reads).

Settings (each tunable in [default / 4, 4 default], log): ``max_position_m`` (0.03),
``max_angle_rad`` (0.02), ``max_velocity_m_s`` (0.3), ``max_angular_rate_rad_s`` (1.0),
``max_integral_m_s`` (0.03), ``max_voltage_v`` (1.0): the defaults of the centralized LQR
(:mod:`mjbench.laws.centralized`), so the two differ only in what they know.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from mjbench.laws.api import AgentContext, LawError, Tunable
from mjbench.laws.centralized import BRYSON_DEFAULTS, BRYSON_STATE_SETTINGS, stacked_discrete_model
from mjbench.laws.consensus import ConsensusLaw

LQI_SETTINGS = ("max_position_m", "max_angle_rad", "max_velocity_m_s", "max_angular_rate_rad_s", "max_integral_m_s",
                "max_voltage_v")


def lqi_gain(A, B, C, period_s: float, state_weights, integrator_weight: float, voltage_weight: float) -> np.ndarray:
    """[K_x (n), K_z] of u = -K_x x - K_z z for one agent (module docstring); weights on the diagonal."""
    F, G = stacked_discrete_model([(A, B, C)], period_s)
    n = np.asarray(A).shape[0]
    Q = np.diag(np.concatenate([np.asarray(state_weights, dtype=float).reshape(n), [integrator_weight]]))
    R = np.array([[voltage_weight]])
    S = scipy.linalg.solve_discrete_are(F, G, Q, R)
    return np.linalg.solve(R + G.T @ S @ G, G.T @ S @ F)[0]


class DistributedLQILaw(ConsensusLaw):
    """Per-agent discrete LQI towards the neighbours' broadcast outputs (module docstring)."""

    name = "lqi"
    summary = "distributed LQI: each agent's own discrete LQR with integral action towards its neighbours' outputs"
    tunables = tuple(Tunable(key, BRYSON_DEFAULTS[key][0] / 4.0, BRYSON_DEFAULTS[key][0] * 4.0, log=True,
                             description=BRYSON_DEFAULTS[key][1].replace("y_i - y0", "y_i - r_i"))
                     for key in LQI_SETTINGS)

    def __init__(self, max_position_m: float = 0.03, max_angle_rad: float = 0.02, max_velocity_m_s: float = 0.3,
                 max_angular_rate_rad_s: float = 1.0, max_integral_m_s: float = 0.03, max_voltage_v: float = 1.0):
        limits = dict(max_position_m=max_position_m, max_angle_rad=max_angle_rad, max_velocity_m_s=max_velocity_m_s,
                      max_angular_rate_rad_s=max_angular_rate_rad_s, max_integral_m_s=max_integral_m_s,
                      max_voltage_v=max_voltage_v)
        for key, value in limits.items():
            if isinstance(value, bool) or not (isinstance(value, (int, float)) and value > 0.0 and np.isfinite(value)):
                raise ValueError(f"{key} must be a finite number > 0, got {value!r}")
        self.limits = {k: float(v) for k, v in limits.items()}
        self._settings = dict(self.limits)

    def setup(self, context: AgentContext) -> None:
        L = self.limits
        try:
            weights = [1.0 / L[BRYSON_STATE_SETTINGS[name]] ** 2 for name in context.state_names]
            K = lqi_gain(context.A, context.B, context.C, context.period_s, weights, 1.0 / L["max_integral_m_s"] ** 2,
                         1.0 / L["max_voltage_v"] ** 2)
        except (np.linalg.LinAlgError, ValueError, KeyError) as error:
            raise LawError(f"law {self.name!r}, agent {context.name!r}: no LQI design ({type(error).__name__}: {error})") from None
        self.context = context
        # what ConsensusLaw.step and the compiled kernel's consensus kind read (mjbench/fast/layout.py)
        self.K1 = K[:-1].copy()
        self.K2 = float(K[-1])
        self.C = np.asarray(context.C, dtype=float).reshape(-1)
        self.feedforward = float(self.K1 @ self.C)  # K_x C^T
        self.z = 0.0
        self.r = 0.0
