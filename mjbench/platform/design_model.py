"""The nominal design model A_i, B_i, C_i of thesis eq. 2.21-2.24, computed from physical parameters.

This is the model the controller is *designed* on. It has no Coulomb or stick-slip
friction, no cable and ideal sensors. The true plant is the MuJoCo model built by
:mod:`mjbench.platform.builder`; the two are different objects on purpose.

Cart with pendulum, state x = [x, theta, xdot, thetadot] (m, rad, m/s, rad/s), theta = 0
upright, positive theta tilting the rod towards -x (the Quanser / thesis convention). With

    J_eq = M + eta_g K_g^2 J_m / r_mp^2                       (reflected mass, kg)
    J_T  = J_eq J_p + J_eq m_p l_p^2 + m_p J_p                (thesis, below eq. 2.24)
    B_e  = B_eq + eta_g K_g^2 eta_m K_t K_m / (r_mp^2 R_m)     (viscous + back-EMF, N s/m)
    b_u  = eta_g K_g eta_m K_t / (r_mp R_m)                    (N per V)

the linearization about the upright rest state is

    A = [[0, 0,                         1,                     0                  ],
         [0, 0,                         0,                     1                  ],
         [0, m_p^2 l_p^2 g / J_T,       -(J_p + m_p l_p^2) B_e / J_T, -m_p l_p B_p / J_T ],
         [0, (J_eq + m_p) m_p l_p g / J_T, -m_p l_p B_e / J_T,  -(J_eq + m_p) B_p / J_T]]
    B = [0, 0, (J_p + m_p l_p^2) b_u / J_T, m_p l_p b_u / J_T]^T
    C = [1, 0, 0, 0]

Bare cart, state x = [x, xdot]:  A = [[0, 1], [0, -B_e / J_eq]],  B = [0, b_u / J_eq]^T,  C = [1, 0].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mjbench.platform.parameters import GRAVITY_M_S2, CartParameters, MotorParameters, PendulumParameters


@dataclass(frozen=True)
class DesignModel:
    """A continuous-time LTI model x' = A x + B u, y = C x of one agent (eq. 2.21).

    Attributes:
        A: state matrix, shape (n, n).
        B: input matrix, shape (n, 1); input is motor voltage (V).
        C: output matrix, shape (1, n); output is cart position (m).
        state_names: names of the n states, in order.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    state_names: tuple[str, ...]

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    def unstable_eigenvalue(self) -> float | None:
        """The largest real eigenvalue if positive (1/s), else None (the pendulum's fall rate)."""
        lam = np.linalg.eigvals(self.A)
        top = max(lam, key=lambda v: v.real)
        return float(top.real) if top.real > 1e-9 else None


def design_model(
    cart: CartParameters,
    motor: MotorParameters,
    pendulum: PendulumParameters | None,
    gravity_m_s2: float = GRAVITY_M_S2,
) -> DesignModel:
    """Build A_i, B_i, C_i of eq. 2.22-2.24 (pendulum carts) or of the bare cart.

    Args:
        cart: the cart's mass and viscous damping.
        motor: the motor, gearbox and pinion.
        pendulum: the pendulum, or None for a bare cart (agent 2).
        gravity_m_s2: g (m/s^2).
    """
    J_eq = cart.mass_kg + motor.reflected_inertia_kg
    B_e = cart.viscous_damping_n_s_per_m + motor.back_emf_damping_n_s_per_m
    b_u = motor.force_per_volt_n
    if pendulum is None:
        A = np.array([[0.0, 1.0], [0.0, -B_e / J_eq]])
        B = np.array([[0.0], [b_u / J_eq]])
        C = np.array([[1.0, 0.0]])
        return DesignModel(A=A, B=B, C=C, state_names=("x", "xdot"))
    m_p = pendulum.mass_kg
    l_p = pendulum.com_distance_m
    J_p = pendulum.inertia_about_com_kg_m2
    B_p = pendulum.pivot_damping_n_m_s_per_rad
    g = gravity_m_s2
    J_T = J_eq * J_p + J_eq * m_p * l_p**2 + m_p * J_p
    A = np.array(
        [
            [0.0, 0.0, 1.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
            [0.0, m_p**2 * l_p**2 * g / J_T, -(J_p + m_p * l_p**2) * B_e / J_T, -m_p * l_p * B_p / J_T],
            [0.0, (J_eq + m_p) * m_p * l_p * g / J_T, -m_p * l_p * B_e / J_T, -(J_eq + m_p) * B_p / J_T],
        ]
    )
    B = np.array([[0.0], [0.0], [(J_p + m_p * l_p**2) * b_u / J_T], [m_p * l_p * b_u / J_T]])
    C = np.array([[1.0, 0.0, 0.0, 0.0]])
    return DesignModel(A=A, B=B, C=C, state_names=("x", "theta", "xdot", "thetadot"))
