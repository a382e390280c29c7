"""Centralized full-information LQR on the stacked nominal model: what information buys.

It BREAKS THE DISTRIBUTED RULE on purpose (``information = "global"``): every agent reads
every agent's sensors and the leader. A reference for the distributed laws, labelled so in
``mjbench laws`` and the leaderboard.

Stacked discrete model at the control period T (x_i the agents' states, z_i integrators):

    x_i+ = A_d,i x_i + B_d,i u_i         (exact zero-order hold of the design model, eq. 2.21)
    z_i+ = z_i + T (y_i - y0),  y_i = C_i x_i

Cost sum_k X^T Q X + u^T R u with X = [x~_1 .. x~_N, z_1 .. z_N], x~_i = x_i - C_i^T y0, the
weights by Bryson's rule (Bryson and Ho, *Applied Optimal Control*, 1975, Sec. 5.4): each
weight is 1 / (the largest acceptable value)^2,

    Q = diag(1/x_max^2, 1/theta_max^2, 1/xdot_max^2, 1/thetadot_max^2 per agent, 1/z_max^2 per z)
        + (1/d_max^2) sum_{i<j} (y_i - y_j)^2,        R = (1/u_max^2) I_N,

and u = -K X with K from the discrete algebraic Riccati equation (scipy's
``solve_discrete_are``). Defaults: x_max = 3 cm, theta_max = 0.02 rad (1.1 deg), xdot_max =
0.3 m/s, thetadot_max = 1 rad/s, z_max = 0.03 m s, d_max = 3 cm, u_max = 1 V. (Two designs were
tried on the paper scenario: u_max = 5 V with 1 cm / 0.1 m/s / 0.5 rad/s kept agents 1 and 3 at
the voltage limit 76-85 % of the time; these round numbers are the second, and were not tuned
further.) Without the formation term the problem decouples and K is block diagonal, each
block the single-agent discrete LQR (a property the tests check). Every agent's instance
keeps all N integrators (identical copies) and applies its own row of K.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from mjbench.control.ordered import dot
from mjbench.laws.api import AgentContext, Command, Inputs, Law, LawError, LogField, Tunable


def stacked_discrete_model(models, period_s: float):
    """(Phi, Gam) of the stacked model X+ = Phi X + Gam u (module docstring); models = [(A, B, C)]."""
    ns = [np.asarray(A).shape[0] for A, _, _ in models]
    n_total, N = sum(ns), len(models)
    Phi = np.zeros((n_total + N, n_total + N))
    Gam = np.zeros((n_total + N, N))
    offset = 0
    for i, ((A, B, C), n) in enumerate(zip(models, ns)):
        M = np.zeros((n + 1, n + 1))
        M[:n, :n] = A
        M[:n, n:] = np.asarray(B).reshape(n, 1)
        E = scipy.linalg.expm(M * period_s)
        Phi[offset : offset + n, offset : offset + n] = E[:n, :n]
        Gam[offset : offset + n, i] = E[:n, n]
        Phi[n_total + i, offset : offset + n] = period_s * np.asarray(C).reshape(n)
        Phi[n_total + i, n_total + i] = 1.0
        offset += n
    return Phi, Gam


def stacked_weights(models, state_weights, integrator_weight: float, formation_weight: float) -> np.ndarray:
    """Q of the module docstring: ``state_weights[i]`` (n_i,) the diagonal weights of agent i's
    states, ``integrator_weight`` of each z_i, ``formation_weight`` of each (y_i - y_j)^2."""
    ns = [np.asarray(A).shape[0] for A, _, _ in models]
    n_total, N = sum(ns), len(models)
    Q = np.zeros((n_total + N, n_total + N))
    Q[:n_total, :n_total] = np.diag(np.concatenate([np.asarray(w, dtype=float).reshape(n) for w, n in zip(state_weights, ns)]))
    Q[n_total:, n_total:] = integrator_weight * np.eye(N)
    outputs = np.zeros((N, n_total + N))  # y = Cy X
    offset = 0
    for i, ((_, _, C), n) in enumerate(zip(models, ns)):
        outputs[i, offset : offset + n] = np.asarray(C).reshape(n)
        offset += n
    for i in range(N):
        for j in range(i + 1, N):
            d = outputs[i] - outputs[j]
            Q += formation_weight * np.outer(d, d)
    return Q


BRYSON_DEFAULTS = {"max_position_m": (0.03, "the largest acceptable cart position error (m)"),
                   "max_angle_rad": (0.02, "the largest acceptable pendulum angle (rad)"),
                   "max_velocity_m_s": (0.3, "the largest acceptable cart speed (m/s)"),
                   "max_angular_rate_rad_s": (1.0, "the largest acceptable pendulum rate (rad/s)"),
                   "max_integral_m_s": (0.03, "the largest acceptable integral of y_i - y0 (m s)"),
                   "max_formation_m": (0.03, "the largest acceptable formation error y_i - y_j (m)"),
                   "max_voltage_v": (1.0, "the largest acceptable voltage (V)")}
"""Bryson's limits: {setting: (default, meaning)}; each is tunable in [default / 4, 4 default], log."""

BRYSON_STATE_SETTINGS = {"x": "max_position_m", "theta": "max_angle_rad", "xdot": "max_velocity_m_s",
                         "thetadot": "max_angular_rate_rad_s"}


def bryson_state_weights(state_names, limits: dict) -> list[np.ndarray]:
    """1 / limit^2 for every state of every agent (``limits`` keyed by BRYSON_STATE_SETTINGS' values)."""
    return [np.array([1.0 / limits[BRYSON_STATE_SETTINGS[name]] ** 2 for name in names]) for names in state_names]


def centralized_lqr_gain(models, period_s: float, Q: np.ndarray, R: np.ndarray) -> np.ndarray:
    """K (N, n_total + N) of u = -K X (module docstring) for the weights Q, R."""
    Phi, Gam = stacked_discrete_model(models, period_s)
    S = scipy.linalg.solve_discrete_are(Phi, Gam, Q, R)
    return np.linalg.solve(R + Gam.T @ S @ Gam, Gam.T @ S @ Phi)


class CentralizedLQRLaw(Law):
    """Centralized discrete LQR on the stacked nominal model (module docstring).

    Settings (Bryson's rule, the largest acceptable values): max_position_m (0.03),
    max_angle_rad (0.02), max_velocity_m_s (0.3), max_angular_rate_rad_s (1.0),
    max_integral_m_s (0.03), max_formation_m (0.03), max_voltage_v (1.0). Each is tunable in
    [default / 4, 4 default] on a log scale (:data:`BRYSON_DEFAULTS`).
    """

    name = "lqr_centralized"
    summary = "CENTRALIZED (breaks the distributed rule): full-information discrete LQR on the stacked nominal model"
    information = "global"
    fields = (LogField("z_all", "m s", "every agent's integrator of y_j - y0 (this agent's copy)", "N"),)
    tunables = tuple(Tunable(key, default / 4.0, default * 4.0, log=True, description=meaning)
                     for key, (default, meaning) in BRYSON_DEFAULTS.items())

    def __init__(self, max_position_m: float = 0.03, max_angle_rad: float = 0.02, max_velocity_m_s: float = 0.3,
                 max_angular_rate_rad_s: float = 1.0, max_integral_m_s: float = 0.03, max_formation_m: float = 0.03,
                 max_voltage_v: float = 1.0):
        limits = dict(max_position_m=max_position_m, max_angle_rad=max_angle_rad, max_velocity_m_s=max_velocity_m_s,
                      max_angular_rate_rad_s=max_angular_rate_rad_s, max_integral_m_s=max_integral_m_s,
                      max_formation_m=max_formation_m, max_voltage_v=max_voltage_v)
        for key, value in limits.items():
            if not (isinstance(value, (int, float)) and value > 0.0 and np.isfinite(value)):
                raise ValueError(f"{key} must be a finite number > 0, got {value!r}")
        self.limits = {k: float(v) for k, v in limits.items()}
        self._settings = dict(self.limits)

    def setup(self, context: AgentContext) -> None:
        self.context = context
        if not context.all_models:
            raise LawError(f"law {self.name!r}, agent {context.name!r}: needs the global context (information = 'global')")
        L = self.limits
        N = len(context.all_models)
        try:
            Q = stacked_weights(context.all_models, bryson_state_weights(context.all_state_names, L),
                                1.0 / L["max_integral_m_s"] ** 2, 1.0 / L["max_formation_m"] ** 2)
            K = centralized_lqr_gain(context.all_models, context.period_s, Q, np.eye(N) / L["max_voltage_v"] ** 2)
        except (np.linalg.LinAlgError, ValueError) as error:
            raise LawError(f"law {self.name!r}: the discrete Riccati equation has no stabilizing solution ({error})") from None
        self.row = K[context.index].copy()
        self.C = [np.asarray(C, dtype=float).reshape(-1) for _, _, C in context.all_models]
        self.z = np.zeros(N)

    def step(self, inputs: Inputs) -> Command:
        y0 = float(inputs.leader_message)
        deviations = [x - C * y0 for x, C in zip(inputs.all_measurements, self.C)]
        X = np.concatenate(deviations + [self.z])
        u = -dot(self.row, X)
        outputs = np.array([dot(C, x) for x, C in zip(inputs.all_measurements, self.C)])
        self.z = self.z + self.context.period_s * (outputs - y0)
        own = outputs[self.context.index]
        return Command(u, own, y0)

    def log(self) -> dict:
        return {"z_all": self.z.copy()}
