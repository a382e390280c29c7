"""Thesis Table 2.4: the experimental controller parameters, keyed by pendulum kind.

Agent 1 = cart + long pendulum (``"long"``), agent 2 = bare cart (``"none"``),
agent 3 = cart + medium pendulum (``"medium"``). Units: state x = [x, theta, xdot, thetadot]
(m, rad, m/s, rad/s) or [x, xdot]; K1 in V per state unit, K2 in V / (m s) (z integrates
metres), Gamma_W diagonal (adaptive gain), W_max = 2 (projection bound on ||W_hat||, same
units as W_hat: V per basis unit), eps = 0.01 (projection tolerance). The basis is
sigma = [1, x, theta, xdot, thetadot] (agents 1, 3) or [1, x, xdot] (agent 2).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class AgentGains:
    """One row of Table 2.4.

    Attributes:
        kind: pendulum kind, "long", "none" or "medium".
        k1_row: K1 entries (V per state unit), n numbers.
        k2: K2 (V / (m s)).
        gamma_w_diagonal: the diagonal of Gamma_W, s numbers (s = n + 1, bias first).
        w_max: projection norm bound W_max.
        eps: projection tolerance epsilon_theta.
    """

    kind: str
    k1_row: tuple[float, ...]
    k2: float
    gamma_w_diagonal: tuple[float, ...]
    w_max: float = 2.0
    eps: float = 0.01

    @property
    def K1(self) -> np.ndarray:
        """K1, shape (1, n)."""
        return np.array([self.k1_row], dtype=float)

    @property
    def K2(self) -> np.ndarray:
        """K2, shape (1, 1)."""
        return np.array([[self.k2]], dtype=float)

    @property
    def Gamma_W(self) -> np.ndarray:
        """Gamma_W = diag(gamma_w_diagonal), shape (s, s)."""
        return np.diag(np.array(self.gamma_w_diagonal, dtype=float))


TABLE_2_4: dict[str, AgentGains] = {
    "long": AgentGains(
        kind="long",
        k1_row=(-61.7064, 137.1485, -47.1679, 25.3439),
        k2=-20.0,
        gamma_w_diagonal=(420.0, 350.0, 350.0, 350.0, 350.0),
    ),
    "none": AgentGains(
        kind="none",
        k1_row=(323.5980, 18.6588),
        k2=141.4214,
        gamma_w_diagonal=(5.0, 5.0, 5.0),
    ),
    "medium": AgentGains(
        kind="medium",
        k1_row=(-35.5580, 61.6055, -27.9752, 8.7089),
        k2=-12.2474,
        gamma_w_diagonal=(448.0, 336.0, 224.0, 168.0, 28.0),
    ),
}
"""Table 2.4, keyed by pendulum kind."""

THESIS_AGENT_KINDS: tuple[str, ...] = ("long", "none", "medium")
"""Pendulum kind of thesis agents 1, 2, 3, in order."""


def table_2_4_gains(kind: str) -> AgentGains:
    """The Table 2.4 row for a pendulum kind ("long", "none", "medium")."""
    try:
        return TABLE_2_4[kind]
    except KeyError:
        raise ValueError(f"no Table 2.4 gains for pendulum kind {kind!r}; known: {sorted(TABLE_2_4)}") from None
