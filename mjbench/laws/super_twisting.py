"""Super-twisting sliding mode on the thesis' nominal law: ``super_twisting``.

An inverted pendulum cart cannot be driven by a sliding variable of the cart error alone (the
pendulum is unstable), so the super-twisting term rides on the stabilizing nominal law, thesis
Table 2.1 without adaptation (``u_n = -K1 x - K2 z``, its reference model and broadcast
y_r = C x_r, as :class:`~mjbench.laws.thesis.ThesisLaw`):

    u = u_n + u_st                                                                       (1)

Sliding variable. xi~ = [x - x_r; z - z_r] is the deviation from the reference model; on the
agent's nominal model with an input disturbance d (V) it obeys xi~' = A_f xi~ + Bbar (u_st + d),
A_f, Bbar and P (A_f^T P + P A_f = -Q) as the thesis law's agent has them. The sliding variable
is the thesis' own adaptation signal xi~^T P Bbar, normalized by b = Bbar^T P Bbar > 0:

    s = Bbar^T P xi~ / b,     s' = r^T xi~ + u_st + d,   r^T = Bbar^T P A_f / b,          (2)

(relative degree one in u, unit input gain; s in V s). Why this s: with V = xi~^T P xi~,
V' = -xi~^T Q xi~ + 2 b s (u_st + d), so on s = 0 the error decays (V' = -xi~^T Q xi~ < 0)
whatever u_st is: the sliding motion is the reference model's, and s = 0 reached in finite
time makes xi~ -> 0 exponentially.

Super-twisting (Levant 1993), with the equivalent control u_eq = -r^T xi~ (setting
``equivalent_control``, default true) so that the s-dynamics are exactly the textbook ones:

    u_st = u_eq - k1 |s|^(1/2) sign(s) + v,   v' = -k2 sign(s),                           (3)
    s' = -k1 |s|^(1/2) sign(s) + v + d.                                                   (4)

Gains. With |d'| <= L (V/s), Levant's sufficient condition for finite-time convergence of
(4) to s = s' = 0 (unit input gain) is

    k2 > L,    k1^2 >= 4 L (k2 + L) / (k2 - L)                                            (5)

(A. Levant, "Sliding order and sliding accuracy in sliding mode control", Int. J. Control
58(6), 1993, pp. 1247-1263; J. A. Moreno and M. Osorio, "Strict Lyapunov functions for the
super-twisting algorithm", IEEE Trans. Autom. Control 57(4), 2012, pp. 1035-1040, give a strict
quadratic-like Lyapunov function and the finite-time bound for this class). L comes from the
setting ``force_rate_bound_n_per_s`` (a stated bound on the rate of the unmodeled force,
N/s): L = rate / b_u, b_u = ``context.force_per_volt_n``. The gains are parametrized inside
(5): k2 = alpha L (alpha > 1, ``integral_margin``), k1 = beta k1_min(k2) (beta >= 1,
``proportional_margin``), k1_min(k2) = 2 sqrt(L (k2 + L) / (k2 - L)), so the tuner never leaves
the region; gains given explicitly (``k1``, ``k2``) are checked at setup against (5) and refused
(LawError) with the bound and the smallest gains that satisfy it.

Without the equivalent control (``equivalent_control: false``) the perturbation of (4) is
d + r^T xi~ and (5) holds for it only if its rate, xi~'s included, stays below L: the nominal
feedback then keeps acting on xi~ in full, and the check covers d alone.

Discretization at T: s, u_st from the measurement at t_k; v integrated by forward Euler,
v+ = v - T k2 sign(s) (the rate is the period's sign, held). The discrete super-twisting's
accuracy is |s| = O(T^2), |s'| = O(T) (Levant 1993) on the ideal sampled loop; here s is built
from the 10 Hz filtered velocities (a lag of ~2 zeta / w_c = 29 ms), which dominates: the
chattering amplitude is set by that lag, not by T. No boundary layer: the law is the
super-twisting algorithm itself (a boundary layer makes it a different, continuous law).
sign(0) = 0.

Logs: ``s`` (V s), ``v_v`` (V), ``u_st_v`` (V) and the nominal law's z, x_r, z_r.
"""

from __future__ import annotations

import math

from mjbench.control.ordered import dot, vecmat
from mjbench.laws.api import AgentContext, Inputs, LawError, LogField, Tunable
from mjbench.laws.dob import NOMINAL_FIELDS, _finite
from mjbench.laws.thesis import REFERENCE_TIME_SCALE, ThesisLaw


def sign(value: float) -> float:
    """sign(s) in {-1, 0, 1} by two comparisons (kernel.c does the same)."""
    return 1.0 if value > 0.0 else (-1.0 if value < 0.0 else 0.0)


def _k1_squared_bound(k2: float, L: float) -> float:
    """4 L (k2 + L) / (k2 - L), the right-hand side of condition (5) (V s^-1), for k2 > L."""
    return 4.0 * L * (k2 + L) / (k2 - L)


def minimum_k1(k2: float, L: float) -> float:
    """k1_min(k2) = 2 sqrt(L (k2 + L) / (k2 - L)) of condition (5), for k2 > L (V^(1/2) s^(-1/2)).

    The smallest double whose square, as ``levant_condition_holds`` computes it, meets the bound:
    sqrt of the bound, raised by an ulp while its square rounds below it (2 sqrt(x) squared can
    round to just under 4 x). So beta k1_min with beta >= 1 always passes the check at setup
    (rounding is monotone: fl(beta m) >= m, fl(k1 k1) >= fl(m m))."""
    bound = _k1_squared_bound(k2, L)
    m = math.sqrt(bound)
    while m * m < bound:
        m = math.nextafter(m, math.inf)
    return m


def levant_condition_holds(k1: float, k2: float, L: float) -> bool:
    """Condition (5): k2 > L and k1^2 >= 4 L (k2 + L) / (k2 - L)."""
    return k2 > L and k1 * k1 >= _k1_squared_bound(k2, L)


class SuperTwistingLaw(ThesisLaw):
    """Nominal Table 2.1 law plus a super-twisting term on s = Bbar^T P xi~ / b (module docstring)."""

    name = "super_twisting"
    summary = "nominal law -K1 x - K2 z plus super-twisting on s = Bbar'P xi~ / Bbar'P Bbar (Levant), gains checked"
    fields = NOMINAL_FIELDS + (
        LogField("s", "V s", "the sliding variable Bbar^T P xi~ / (Bbar^T P Bbar)"),
        LogField("v_v", "V", "the super-twisting integral term v"),
        LogField("u_st_v", "V", "the super-twisting voltage added to the nominal law"),
    )
    tunables = (
        Tunable("force_rate_bound_n_per_s", 1.0, 100.0, log=True,
                description="the stated bound on the unmodeled force's rate (N/s): L = bound / b_u"),
        Tunable("integral_margin", 1.2, 10.0, log=True, description="alpha: k2 = alpha L (-)"),
        Tunable("proportional_margin", 1.0, 5.0, log=True, description="beta: k1 = beta k1_min(k2) (-)"),
        REFERENCE_TIME_SCALE,
    )
    adaptive = False

    def __init__(self, force_rate_bound_n_per_s: float = 10.0, integral_margin: float = 2.0,
                 proportional_margin: float = 1.5, k1: float | None = None, k2: float | None = None,
                 equivalent_control: bool = True, reference_discretization: str = "zoh",
                 reference_time_scale: float = 1.0):
        super().__init__(reference_discretization, reference_time_scale=reference_time_scale)
        self.force_rate_bound_n_per_s = _finite("force_rate_bound_n_per_s", force_rate_bound_n_per_s, positive=True)
        self.integral_margin = _finite("integral_margin", integral_margin)
        if not self.integral_margin > 1.0:
            raise ValueError(f"integral_margin must be > 1 (k2 = alpha L > L), got {integral_margin!r}")
        self.proportional_margin = _finite("proportional_margin", proportional_margin)
        if not self.proportional_margin >= 1.0:
            raise ValueError(f"proportional_margin must be >= 1 (k1 = beta k1_min), got {proportional_margin!r}")
        self.k1_setting = None if k1 is None else _finite("k1", k1, positive=True)
        self.k2_setting = None if k2 is None else _finite("k2", k2, positive=True)
        if not isinstance(equivalent_control, bool):
            raise ValueError(f"equivalent_control must be true or false, got {equivalent_control!r}")
        self.equivalent_control = equivalent_control
        self.s = 0.0
        self.v = 0.0
        self.u_st = 0.0
        self._settings = {"force_rate_bound_n_per_s": self.force_rate_bound_n_per_s,
                          "integral_margin": self.integral_margin, "proportional_margin": self.proportional_margin,
                          "k1": self.k1_setting, "k2": self.k2_setting, "equivalent_control": equivalent_control,
                          "reference_discretization": reference_discretization,
                          "reference_time_scale": self.reference_time_scale}

    def setup(self, context: AgentContext) -> None:
        super().setup(context)
        agent = self.agent
        Bbar = agent.Bbar[:, 0]
        self.b = dot(vecmat(Bbar, agent.P), Bbar)  # Bbar^T P Bbar > 0 (P > 0)
        self.r = (Bbar @ agent.P @ agent.A_f) / self.b  # (n+1,) r^T of eq. 2 (set-up product: numpy)
        self.L = self.force_rate_bound_n_per_s / float(context.force_per_volt_n)  # V/s
        L = self.L
        k2 = self.integral_margin * L if self.k2_setting is None else self.k2_setting
        k1 = self.proportional_margin * minimum_k1(k2, L) if self.k1_setting is None and k2 > L else self.k1_setting
        if k1 is None or not levant_condition_holds(k1, k2, L):
            smallest = f"k1 >= {minimum_k1(k2, L):.6g}" if k2 > L else f"k2 > {L:.6g} (then k1 >= k1_min(k2))"
            raise LawError(
                f"law 'super_twisting', agent {context.name!r}: gains k1 = {k1}, k2 = {k2:.6g} violate Levant's sufficient "
                f"condition k2 > L, k1^2 >= 4 L (k2 + L) / (k2 - L) for L = force_rate_bound_n_per_s / force_per_volt_n = "
                f"{self.force_rate_bound_n_per_s:g} / {context.force_per_volt_n:.6g} = {L:.6g} V/s; smallest: {smallest} "
                f"(e.g. k2 = {2.0 * L:.6g}, k1 = {minimum_k1(2.0 * L, L):.6g})")
        self.k1, self.k2 = float(k1), float(k2)
        self.period = float(context.period_s)

    def sliding_variable(self, x) -> float:
        """s = (xi~^T P) . Bbar / b, xi~ = [x - x_r; z - z_r], in the thesis agent's order (eq. 2)."""
        agent = self.agent
        return dot(vecmat(agent.xi_tilde(x), agent.P), agent.Bbar[:, 0]) / self.b

    def extra_voltage(self, inputs: Inputs) -> float:
        x = inputs.measurement
        s = self.sliding_variable(x)
        u = -(self.k1 * math.sqrt(abs(s)) * sign(s)) + self.v
        if self.equivalent_control:
            u = u - dot(self.r, self.agent.xi_tilde(x))
        self.s = s
        self.u_st = u
        self.v = self.v - self.period * (self.k2 * sign(s))
        return u

    def log(self) -> dict:
        agent = self.agent
        return {"z": agent.z, "x_r": agent.xr.copy(), "z_r": agent.zr, "s": self.s, "v_v": self.v, "u_st_v": self.u_st}

