"""The thesis' Table 2.1 law and its robust-adaptive and friction-compensated variants.

* :class:`ThesisLaw` (``thesis``): Table 2.1 exactly (eq. 2.6-2.8, 2.17, 2.19, 2.20), the
  projection-based adaptive augmentation on as the scenario's ``adaptation`` says. It wraps
  the reference implementation :class:`~mjbench.control.agent_law.DistributedAdaptiveAgent`.
* :class:`SigmaModificationLaw` (``sigma_mod``): the same law with the projection replaced by
  the sigma-modification leak (Ioannou and Kokotovic, *Adaptive Systems with Reduced Models*,
  1983; Ioannou and Sun, *Robust Adaptive Control*, 1996, Sec. 8.4.1):
  W' = Gamma (sigma(x) xi~^T P Bbar - sigma_s W).
* :class:`EModificationLaw` (``e_mod``): Narendra and Annaswamy's e-modification (IEEE TAC
  32(2), 1987): W' = Gamma (sigma(x) xi~^T P Bbar - sigma_e |xi~^T P Bbar| W).
* :class:`FrictionCompensationLaw` (``friction_comp``): the nominal law u_n = -K1 x - K2 z
  (adaptation off) plus a model-based Coulomb compensator u_fc = (F_c_hat / b_u)
  tanh(xdot / v_s), the practitioner's first try (e.g. Olsson et al., "Friction models and
  friction compensation", Eur. J. Control 4, 1998): F_c_hat is a guess of the Coulomb force
  (N), b_u the nominal force per volt (N/V), v_s a smoothing speed (m/s).

With Gamma diagonal and the rate's inputs held over a period (as for the projection law),
both leaks are linear ODEs per weight, w_j' = Y_j - a_j w_j with a_j = sigma_s Gamma_jj
(sigma-mod) or sigma_e |xi~^T P Bbar| Gamma_jj (e-mod), integrated exactly:

    w_j+ = exp(-a_j T) w_j + (-expm1(-a_j T) / a_j) Y_j     (w_j + T Y_j for a_j = 0),

so they need no sub-steps and no W_max guard (what the leak bounds, it bounds by itself).

Tunable settings (``Law.tunables``, docs/laws.md "Tunable settings"): every law of the family
takes ``gamma_scale`` (Gamma = k Gamma_W) and ``reference_time_scale`` (xi_r' = s (A_f xi_r +
B_f mu), P for s A_f); ``thesis`` and ``friction_comp`` also ``w_max_scale`` (W_max = k w_max;
the leaky laws have no projection, so no W_max to scale). All default to 1.0, the law as before.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

from mjbench.control.agent_law import DistributedAdaptiveAgent, check_reference_time_scale
from mjbench.control.ordered import dot, norm, vecmat
from mjbench.laws.api import AgentContext, Command, Inputs, Law, LawError, LogField, Tunable

THESIS_FIELDS = (
    LogField("W_hat", "V", "estimated weights What_i (one column, basis [1, x])", "n+1"),
    LogField("W_hat_norm", "V", "||What_i|| (Frobenius)"),
    LogField("W_max", "V", "projection bound W_max"),
    LogField("z", "m s", "distributed integrator state z_i (eq. 2.19)"),
    LogField("x_r", "SI", "reference-model state x_ri (eq. 2.6)", "n"),
    LogField("z_r", "m s", "reference-model integrator state z_ri (eq. 2.7)"),
)

GAMMA_SCALE = Tunable("gamma_scale", 0.1, 10.0, log=True,
                      description="multiplies the scenario's adaptive gain Gamma_W (-)")
W_MAX_SCALE = Tunable("w_max_scale", 0.25, 4.0, log=True,
                      description="multiplies the projection bound w_max (-)")
REFERENCE_TIME_SCALE = Tunable("reference_time_scale", 0.5, 2.0, log=True,
                               description="the reference model runs s times faster, poles times s (-)")


def positive_scale(name: str, value) -> float:
    """A multiplier setting as a float: a finite number > 0, else a ValueError naming it."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value) or not value > 0.0:
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return float(value)


class ThesisLaw(Law):
    """Thesis Table 2.1: reference model, distributed integrator, projection-based adaptation.

    Settings (the three scales default to 1.0: the thesis' law bit for bit):
        reference_discretization: "zoh" (default) or "sampled_loop"
            (:mod:`mjbench.control.agent_law`).
        gamma_scale: k, the adaptive gain is k Gamma_W (the scenario's Gamma_W).
        w_max_scale: k, the projection bound is k w_max.
        reference_time_scale: s, the reference model runs s times faster,
            xi_r' = s (A_f xi_r + B_f mu), and P solves the Lyapunov equation of s A_f
            ("zoh" only).
    """

    name = "thesis"
    summary = "Table 2.1: reference model + distributed integrator + projection adaptive law (eq. 2.17-2.20)"
    fields = THESIS_FIELDS
    tunables = (GAMMA_SCALE, W_MAX_SCALE, REFERENCE_TIME_SCALE)
    adaptive = True

    def __init__(self, reference_discretization: str = "zoh", gamma_scale: float = 1.0, w_max_scale: float = 1.0,
                 reference_time_scale: float = 1.0):
        if reference_discretization not in ("zoh", "sampled_loop"):
            raise ValueError(f"reference_discretization must be 'zoh' or 'sampled_loop', got {reference_discretization!r}")
        self.reference_discretization = reference_discretization
        self.gamma_scale = positive_scale("gamma_scale", gamma_scale)
        self.w_max_scale = positive_scale("w_max_scale", w_max_scale)
        self.reference_time_scale = check_reference_time_scale(reference_time_scale, reference_discretization)
        self._settings = {"reference_discretization": reference_discretization, "gamma_scale": self.gamma_scale,
                          "w_max_scale": self.w_max_scale, "reference_time_scale": self.reference_time_scale}

    def setup(self, context: AgentContext) -> None:
        self.bind(context, self._make_agent(context))

    def bind(self, context, agent: DistributedAdaptiveAgent) -> None:
        """Drive ``agent`` (an existing Table 2.1 agent) with ``context``'s period, weights a_ij,
        k_i and adaptation schedule; ``setup`` binds a freshly designed one."""
        self.context = context
        self.agent = agent
        self._a = tuple(context.in_weights)
        self._k = context.leader_gain

    def _make_agent(self, context: AgentContext) -> DistributedAdaptiveAgent:
        return DistributedAdaptiveAgent.from_design(
            context.A, context.B, context.C, context.K1, context.K2, self.gamma_scale * context.Gamma_W,
            self.w_max_scale * context.w_max, context.projection_epsilon,
            Q=context.lyapunov_q_scale * np.eye(context.n_states + 1),
            reference_discretization=self.reference_discretization, reference_time_scale=self.reference_time_scale,
        )

    def adaptation_on(self, t: float) -> bool:
        return self.adaptive and self.context.adaptation.is_on(t)

    def initial_message(self) -> float:
        return self.agent.y_ref

    def step(self, inputs: Inputs) -> Command:
        agent = self.agent
        args = (inputs.measurement, inputs.neighbour_messages, inputs.leader_message, self._a, self._k,
                self.adaptation_on(inputs.time_s))
        u = agent.control(*args) + self.extra_voltage(inputs)
        reference = agent.y_ref
        agent.advance(self.context.period_s, *args)
        return Command(u, agent.y_ref, reference)

    def extra_voltage(self, inputs: Inputs) -> float:
        return 0.0

    def log(self) -> dict:
        agent = self.agent
        return {
            "W_hat": agent.W_hat[:, 0].copy(),
            "W_hat_norm": norm(agent.W_hat),
            "W_max": agent.W_max,
            "z": agent.z,
            "x_r": agent.xr.copy(),
            "z_r": agent.zr,
        }

    # compatibility with code that reads the agent's states directly (the MCAP sink, tests)
    W_hat = property(lambda self: self.agent.W_hat)
    W_max = property(lambda self: self.agent.W_max)
    xr = property(lambda self: self.agent.xr)
    zr = property(lambda self: self.agent.zr)
    z = property(lambda self: self.agent.z)
    y_ref = property(lambda self: self.agent.y_ref)
    n_states = property(lambda self: self.agent.n_states)


class _LeakyAgent(DistributedAdaptiveAgent):
    """Table 2.1's agent with the projection replaced by an exactly integrated leak (module docstring)."""

    leak_kind = "sigma"
    leak_gain = 0.0

    def weight_update_input(self, x_measured) -> np.ndarray:
        Y = super().weight_update_input(x_measured)
        x = np.asarray(x_measured, dtype=float).reshape(-1)
        self._e_PB = dot(vecmat(self.xi_tilde(x), self.P), self.Bbar[:, 0])
        return Y

    def leak_rates(self) -> list[float]:
        """a_j (1/s) for each weight, at the current period's e_PB."""
        scale = self.leak_gain if self.leak_kind == "sigma" else self.leak_gain * abs(self._e_PB)
        return [scale * float(self.Gamma[j, j]) for j in range(self.n_basis)]

    def _advance_weights(self, dt: float, Y: np.ndarray) -> None:
        W = self.W_hat.copy()
        for j, a in enumerate(self.leak_rates()):
            y = float(Y[j, 0])
            if a > 0.0:
                W[j, 0] = math.exp(-a * dt) * float(W[j, 0]) + (-math.expm1(-a * dt) / a) * y
            else:
                W[j, 0] = float(W[j, 0]) + dt * y
        self.W_hat = W


class SigmaModificationLaw(ThesisLaw):
    """Table 2.1 with sigma-modification instead of the projection (module docstring).

    Settings:
        sigma: the leak sigma_s (1/s per unit of Gamma; default 0.05: with Table 2.4's
            Gamma_W of 28-448 the leak time constants are 0.04-0.7 s).
        reference_discretization, gamma_scale, reference_time_scale: as for :class:`ThesisLaw`
            (no w_max_scale: without the projection W_max does not act).
    """

    name = "sigma_mod"
    summary = "Table 2.1 with sigma-modification W' = Gamma(sigma xi~'PB - sigma_s W) instead of projection"
    fields = THESIS_FIELDS[:2] + THESIS_FIELDS[3:]
    tunables = (Tunable("sigma", 1e-3, 1.0, log=True, description="the leak sigma_s (1/s per unit of Gamma)"),
                GAMMA_SCALE, REFERENCE_TIME_SCALE)
    leak_kind = "sigma"

    def __init__(self, sigma: float = 0.05, reference_discretization: str = "zoh", gamma_scale: float = 1.0,
                 reference_time_scale: float = 1.0):
        super().__init__(reference_discretization, gamma_scale=gamma_scale, reference_time_scale=reference_time_scale)
        if not (isinstance(sigma, (int, float)) and math.isfinite(sigma) and sigma >= 0.0):
            raise ValueError(f"sigma must be a finite number >= 0, got {sigma!r}")
        self.sigma = float(sigma)
        self._settings = {"sigma": self.sigma, "reference_discretization": reference_discretization,
                          "gamma_scale": self.gamma_scale, "reference_time_scale": self.reference_time_scale}

    def _make_agent(self, context: AgentContext) -> DistributedAdaptiveAgent:
        base = super()._make_agent(context)
        if not np.allclose(base.Gamma, np.diag(np.diag(base.Gamma)), rtol=0.0, atol=0.0):
            raise LawError(f"law {self.name!r}, agent {context.name!r}: the exact leak integration needs a diagonal Gamma_W")
        agent = _LeakyAgent.__new__(_LeakyAgent)
        agent.__dict__.update(base.__dict__)
        agent.leak_kind = self.leak_kind
        agent.leak_gain = self.sigma
        agent._e_PB = 0.0
        return agent

    def log(self) -> dict:
        values = super().log()
        values.pop("W_max")
        return values


class EModificationLaw(SigmaModificationLaw):
    """Table 2.1 with e-modification instead of the projection (module docstring).

    Settings:
        sigma: the leak sigma_e (default 1.0: the leak a_j = sigma_e |xi~'PB| Gamma_jj grows
            with the error, as in Narendra and Annaswamy 1987).
    """

    name = "e_mod"
    summary = "Table 2.1 with e-modification W' = Gamma(sigma xi~'PB - sigma_e |xi~'PB| W) instead of projection"
    tunables = (Tunable("sigma", 1e-2, 10.0, log=True, description="the leak sigma_e: a_j = sigma_e |xi~'P Bbar| Gamma_jj"),
                GAMMA_SCALE, REFERENCE_TIME_SCALE)
    leak_kind = "e"

    def __init__(self, sigma: float = 1.0, reference_discretization: str = "zoh", gamma_scale: float = 1.0,
                 reference_time_scale: float = 1.0):
        super().__init__(sigma, reference_discretization, gamma_scale=gamma_scale,
                         reference_time_scale=reference_time_scale)


class FrictionCompensationLaw(ThesisLaw):
    """The nominal law (Table 2.1 without adaptation) plus a Coulomb friction compensator.

    u = -K1 x - K2 z + (F_c_hat / b_u) tanh(xdot / v_s), xdot the measured cart velocity.

    Settings:
        coulomb_guess_n: F_c_hat (N), the guessed Coulomb force (default 1.0, the paper
            scenario's kinetic friction: the best a practitioner can hope to guess).
        smoothing_velocity_m_s: v_s (m/s), default 0.01.
        adaptive: also run the thesis' adaptive augmentation (default false).
        reference_discretization, gamma_scale, w_max_scale, reference_time_scale: as for
            :class:`ThesisLaw` (the first two scales act only with ``adaptive``).
    """

    name = "friction_comp"
    summary = "nominal law u = -K1 x - K2 z plus a Coulomb compensator (F_c_hat / b_u) tanh(xdot / v_s)"
    fields = THESIS_FIELDS + (LogField("u_friction_v", "V", "the compensator's voltage"),)
    tunables = (Tunable("coulomb_guess_n", 0.0, 3.0, description="the guessed Coulomb force F_c_hat (N)"),
                Tunable("smoothing_velocity_m_s", 1e-3, 0.1, log=True, description="the tanh smoothing speed v_s (m/s)"),
                REFERENCE_TIME_SCALE)

    def __init__(self, coulomb_guess_n: float = 1.0, smoothing_velocity_m_s: float = 0.01, adaptive: bool = False,
                 reference_discretization: str = "zoh", gamma_scale: float = 1.0, w_max_scale: float = 1.0,
                 reference_time_scale: float = 1.0):
        super().__init__(reference_discretization, gamma_scale, w_max_scale, reference_time_scale)
        if not (isinstance(coulomb_guess_n, (int, float)) and math.isfinite(coulomb_guess_n)):
            raise ValueError(f"coulomb_guess_n must be a finite number of newtons, got {coulomb_guess_n!r}")
        if not (isinstance(smoothing_velocity_m_s, (int, float)) and smoothing_velocity_m_s > 0.0):
            raise ValueError(f"smoothing_velocity_m_s must be > 0, got {smoothing_velocity_m_s!r}")
        self.coulomb_guess_n = float(coulomb_guess_n)
        self.smoothing_velocity_m_s = float(smoothing_velocity_m_s)
        self.adaptive = bool(adaptive)
        self._u_fc = 0.0
        self._settings = {"coulomb_guess_n": self.coulomb_guess_n,
                          "smoothing_velocity_m_s": self.smoothing_velocity_m_s, "adaptive": self.adaptive,
                          "reference_discretization": reference_discretization, "gamma_scale": self.gamma_scale,
                          "w_max_scale": self.w_max_scale, "reference_time_scale": self.reference_time_scale}

    def setup(self, context: AgentContext) -> None:
        super().setup(context)
        self._velocity_index = context.state_names.index("xdot")
        self._volts_per_newton = 1.0 / context.force_per_volt_n

    def extra_voltage(self, inputs: Inputs) -> float:
        v = float(inputs.measurement[self._velocity_index])
        self._u_fc = compensation_voltage(self.coulomb_guess_n, self._volts_per_newton, v, self.smoothing_velocity_m_s)
        return self._u_fc

    def log(self) -> dict:
        values = super().log()
        values["u_friction_v"] = self._u_fc
        return values


def compensation_voltage(coulomb_n: float, volts_per_newton: float, velocity_m_s: float, smoothing_m_s: float) -> float:
    """u_fc = F_c_hat / b_u * tanh(v / v_s) (V): the force F_c_hat in the direction of motion."""
    return coulomb_n * volts_per_newton * math.tanh(velocity_m_s / smoothing_m_s)
