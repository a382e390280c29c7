"""The plain settings the controllers are designed from (no schema objects).

A scenario's ``controller`` section is resolved into a :class:`GainSettings` once, at the top
of a run (:func:`mjbench.scenario.parts.resolve`); :mod:`mjbench.control.network_setup`
designs every agent from it and the plant's :class:`~mjbench.platform.parts.PlantParts`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping


@dataclass(frozen=True)
class GainOverride:
    """One agent's gains given by hand (Table 2.4 layout; sigma(x) = [1, x]).

    Attributes:
        K1: n entries (V per state unit); K2: V / (m s); gamma_w: the n + 1 diagonal entries
        of Gamma_W, bias first.
    """

    K1: tuple[float, ...]
    K2: float
    gamma_w: tuple[float, ...]


@dataclass(frozen=True)
class GainSettings:
    """How every agent's gains are chosen and the projection and Lyapunov settings they share.

    Attributes:
        source: ``"thesis"`` (Table 2.4 by pendulum kind) or ``"lqr"`` (designed on the nominal model).
        overrides: per-agent gains by name, taking precedence over ``source``.
        lqr_state_weight: diag Q entries for the states (empty: all 1); lqr_integrator_weight:
            Q's entry for z; lqr_input_weight: R.
        default_gamma_w: Gamma_W's diagonal for LQR-designed agents.
        w_max: the projection's norm bound W_max; projection_epsilon: its tolerance epsilon_theta.
        lyapunov_q_scale: q in Q = q I of the Lyapunov equation for P (eq. 2.14).
    """

    source: str = "thesis"
    overrides: Mapping[str, GainOverride] = field(default_factory=dict)
    lqr_state_weight: tuple[float, ...] = ()
    lqr_integrator_weight: float = 100.0
    lqr_input_weight: float = 1.0
    default_gamma_w: float = 5.0
    w_max: float = 2.0
    projection_epsilon: float = 0.01
    lyapunov_q_scale: float = 1.0


__all__ = ["GainOverride", "GainSettings"]
