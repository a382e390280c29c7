"""The cart's acceleration on the agent's nominal model, affine in the voltage: a = f + b u.

The filter's model is the nominal rigid-body cart and pendulum of the design model
(:mod:`mjbench.platform.design_model`: the same J_eq, B_e, b_u, m_p, l_p, J_p, B_p, g; no
friction, no cable) without its linearization, so that it stays right for a pendulum far
from upright (a law that lets it fall). With theta from upright, positive tilting the rod
towards -x, the Lagrange equations are

    (J_eq + m_p) xdd - m_p l_p cos(theta) thdd + m_p l_p sin(theta) thd^2 = b_u u - B_e xd
    -m_p l_p cos(theta) xdd + (J_p + m_p l_p^2) thdd - m_p g l_p sin(theta) = -B_p thd

and solving for xdd:

    D   = (J_eq + m_p)(J_p + m_p l_p^2) - m_p^2 l_p^2 cos(theta)^2          (> 0)
    b   = (J_p + m_p l_p^2) b_u / D                                         (m/s^2 per V)
    f   = [(J_p + m_p l_p^2)(-B_e xd - m_p l_p sin(theta) thd^2)
           + m_p l_p cos(theta)(m_p g l_p sin(theta) - B_p thd)] / D          (m/s^2)

At theta = 0 this is row 3 of eq. 2.22's A and B (D = J_T; tested). A bare cart:
f = -B_e xd / J_eq, b = b_u / J_eq.
"""

from __future__ import annotations

import math

from mjbench.platform.parameters import CartParameters, MotorParameters, PendulumParameters


class CartAcceleration:
    """a = f + b u for one agent (see the module docstring).

    Args:
        cart, motor, pendulum: the agent's nominal parameters (pendulum None for a bare cart).
        gravity_m_s2: g (m/s^2).
    """

    def __init__(self, cart: CartParameters, motor: MotorParameters, pendulum: PendulumParameters | None,
                 gravity_m_s2: float):
        self.J_eq = float(cart.mass_kg + motor.reflected_inertia_kg)
        self.B_e = float(cart.viscous_damping_n_s_per_m + motor.back_emf_damping_n_s_per_m)
        self.b_u = float(motor.force_per_volt_n)
        self.has_pendulum = pendulum is not None
        if pendulum is not None:
            self.m = float(pendulum.mass_kg)
            self.l = float(pendulum.com_distance_m)
            self.J_p = float(pendulum.inertia_about_com_kg_m2)
            self.B_p = float(pendulum.pivot_damping_n_m_s_per_rad)
            self.g = float(gravity_m_s2)

    def coefficients(self, readings, velocity: float | None = None) -> tuple[float, float]:
        """(f, b): f in m/s^2, b in m/s^2 per V, from the agent's readings ([x, theta, xdot,
        thetadot] or [x, xdot], m, rad, m/s, rad/s); ``velocity`` (m/s), if given, replaces the
        readings' xdot."""
        if not self.has_pendulum:
            xd = float(readings[1]) if velocity is None else float(velocity)
            return -self.B_e * xd / self.J_eq, self.b_u / self.J_eq
        theta, thd = float(readings[1]), float(readings[3])
        xd = float(readings[2]) if velocity is None else float(velocity)
        m, l, J_p = self.m, self.l, self.J_p
        s, c = math.sin(theta), math.cos(theta)
        rod = J_p + m * l * l
        D = (self.J_eq + m) * rod - m * m * l * l * c * c
        f = (rod * (-self.B_e * xd - m * l * s * thd * thd) + m * l * c * (m * self.g * l * s - self.B_p * thd)) / D
        return f, rod * self.b_u / D
