"""Centralized full-information LQR on the stacked nominal model: what information buys.

It BREAKS THE DISTRIBUTED RULE on purpose (``information = "global"``): every agent reads
every agent's sensors and the leader. An upper bound for the distributed laws, labelled so in
``mjbench laws`` and the leaderboard.

Stacked discrete model at the control period T (x_i the agents' states, z_i integrators):

    x_i+ = A_d,i x_i + B_d,i u_i         (exact zero-order hold of the design model, eq. 2.21)
    z_i+ = z_i + T (y_i - y0),  y_i = C_i x_i

Cost sum_k X^T Q X + u^T R u with X = [x~_1 .. x~_N, z_1 .. z_N], x~_i = x_i - C_i^T y0:

    Q = blockdiag(q_x I_n) (+ q_z on each z_i) + w_f sum_{i<j} (y_i - y_j)^2,  R = r I_N,

and u = -K X with K from the discrete algebraic Riccati equation (scipy's
``solve_discrete_are``). With ``formation_weight = 0`` the problem decouples and K is block
diagonal, each block the single-agent discrete LQR (a property the tests check). Every agent's
instance keeps all N integrators (identical copies) and applies its own row of K.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from mjbench.laws.api import AgentContext, Command, Inputs, Law, LawError, LogField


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


def stacked_weights(models, state_weight: float, integrator_weight: float, formation_weight: float) -> np.ndarray:
    """Q of the module docstring."""
    ns = [np.asarray(A).shape[0] for A, _, _ in models]
    n_total, N = sum(ns), len(models)
    Q = np.zeros((n_total + N, n_total + N))
    Q[:n_total, :n_total] = state_weight * np.eye(n_total)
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


def centralized_lqr_gain(models, period_s: float, state_weight: float = 1.0, integrator_weight: float = 100.0,
                         formation_weight: float = 100.0, input_weight: float = 1.0) -> np.ndarray:
    """K (N, n_total + N) of u = -K X (module docstring)."""
    Phi, Gam = stacked_discrete_model(models, period_s)
    Q = stacked_weights(models, state_weight, integrator_weight, formation_weight)
    R = input_weight * np.eye(len(models))
    S = scipy.linalg.solve_discrete_are(Phi, Gam, Q, R)
    return np.linalg.solve(R + Gam.T @ S @ Gam, Gam.T @ S @ Phi)


class CentralizedLQRLaw(Law):
    """Centralized discrete LQR on the stacked nominal model (module docstring).

    Settings (weights of the cost): state_weight q_x (default 1), integrator_weight q_z
    (default 100), formation_weight w_f (default 100), input_weight r (default 1).
    """

    name = "lqr_centralized"
    summary = "CENTRALIZED (breaks the distributed rule): full-information discrete LQR on the stacked nominal model"
    information = "global"
    fields = (LogField("z_all", "m s", "every agent's integrator of y_j - y0 (this agent's copy)", "N"),)

    def __init__(self, state_weight: float = 1.0, integrator_weight: float = 100.0, formation_weight: float = 100.0,
                 input_weight: float = 1.0):
        for key, value in (("state_weight", state_weight), ("integrator_weight", integrator_weight),
                           ("formation_weight", formation_weight)):
            if not (isinstance(value, (int, float)) and value >= 0.0):
                raise ValueError(f"{key} must be a number >= 0, got {value!r}")
        if not (isinstance(input_weight, (int, float)) and input_weight > 0.0):
            raise ValueError(f"input_weight must be > 0, got {input_weight!r}")
        self.weights = dict(state_weight=float(state_weight), integrator_weight=float(integrator_weight),
                            formation_weight=float(formation_weight), input_weight=float(input_weight))
        self._settings = dict(self.weights)

    def setup(self, context: AgentContext) -> None:
        self.context = context
        if not context.all_models:
            raise LawError(f"law {self.name!r}, agent {context.name!r}: needs the global context (information = 'global')")
        try:
            K = centralized_lqr_gain(context.all_models, context.period_s, **self.weights)
        except (np.linalg.LinAlgError, ValueError) as error:
            raise LawError(f"law {self.name!r}: the discrete Riccati equation has no stabilizing solution ({error})") from None
        self.row = K[context.index].copy()
        self.C = [np.asarray(C, dtype=float).reshape(-1) for _, _, C in context.all_models]
        self.z = np.zeros(len(context.all_models))

    def step(self, inputs: Inputs) -> Command:
        y0 = float(inputs.leader_message)
        deviations = [x - C * y0 for x, C in zip(inputs.all_measurements, self.C)]
        X = np.concatenate(deviations + [self.z])
        u = -float(self.row @ X)
        outputs = np.array([float(C @ x) for x, C in zip(inputs.all_measurements, self.C)])
        self.z = self.z + self.context.period_s * (outputs - y0)
        own = outputs[self.context.index]
        return Command(u, own, y0)

    def log(self) -> dict:
        return {"z_all": self.z.copy()}
