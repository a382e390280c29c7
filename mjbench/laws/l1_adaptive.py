"""L1 adaptive control on the thesis' extended state and reference (``l1_adaptive``).

Source: N. Hovakimyan and C. Cao, *L1 Adaptive Control Theory: Guaranteed Robustness with Fast
Adaptation*, SIAM, 2010, Ch. 2 (state feedback: the state predictor, the projection-based fast
adaptive law and the low-pass filter C(s), Sec. 2.1-2.2; the projection operator of their
Appendix B, the same Pomet-Praly projection as the thesis' eq. 2.1-2.2, reused from
:mod:`mjbench.control.projection`).

One agent, l = m = 1, extended state xi = [x; z] (n + 1), z the distributed integrator of
eq. 2.19 (z' = y - mu, mu the weighted average of the in-neighbours' broadcasts and y0). With
the nominal law u_n = -K1 x - K2 z and u = u_n + u_ad, a plant with the matched uncertainty
theta^T sigma(x), sigma(x) = [1, x] (the thesis' basis), obeys

    xi' = A_f xi + B_f mu + Bbar (u_ad + theta^T sigma(x))                       (1)

(A_f, B_f, Bbar of eq. 2.10-2.12). The law (Hovakimyan and Cao eq. 2.14-2.16 with A_m = A_f):

* state predictor   xi_hat' = A_f xi_hat + B_f mu + Bbar (u_ad + theta_hat^T sigma(x))   (2)
* adaptive law      theta_hat' = Gamma Proj(theta_hat, -sigma(x) xi~^T P Bbar),
                    xi~ = xi_hat - xi,  A_f^T P + P A_f = -q I,  Gamma = gamma I         (3)
* control           u_ad = -C(s)[theta_hat^T sigma(x)],  C(s) = omega_c / (s + omega_c)  (4)

so the predictor error obeys xi~' = A_f xi~ + Bbar (theta_hat - theta)^T sigma, and
V = xi~^T P xi~ + theta~^T Gamma^-1 theta~ has V' <= -q |xi~|^2 (their Lemma 2.2.1 with the
projection's inequality). The projection keeps ||theta_hat|| <= theta_max = theta_max_scale
w_max (the context's w_max, the thesis' W_max).

**Discretization at the control period T** (everything held over the period, as the plant's
voltage is):

* the predictor (2) is the *sampled-data* closed loop the plant sees: the nominal model
  (A, B) under a held voltage, exactly (ZOH), with the held -K1 x_hat - K2 z_hat,
      xi_hat+ = Phi_s xi_hat + Gam_s mu + G_b (u_ad + theta_hat+^T sigma(x)),
  Phi_s = [[A_d - B_d K1, -B_d K2], [T C, 1]], Gam_s = [0; -T], G_b = [B_d; 0], (A_d, B_d)
  the ZOH of (A, B) (the thesis' "sampled_loop" reference step, mjbench.control.agent_law).
  On the nominal plant, sampled exactly, xi~ is then zero to round-off (the continuous A_f
  would leave an O(T) error that the fast adaptation would learn as a fake uncertainty);
* the adaptive law (3): the thesis' sub-stepped forward Euler of theta' = Proj(theta, Y) with
  Y = Gamma sigma(x) (xi - xi_hat)^T P Bbar held (DistributedAdaptiveAgent._advance_weights:
  sub-steps only where the projection's boundary layer needs them, then the theta_max guard).
  The predictor then uses the *new* theta_hat+ (a symplectic Euler step of the
  xi~ - theta~ loop): the sampled loop is an oscillator of frequency
  omega_a ~ sqrt(gamma |sigma|^2 Bbar^T P Bbar) that a plain (explicit) Euler step makes
  unstable at any gamma without damping; the symplectic step is stable up to omega_a T ~ 2.
  **What limits gamma at T**: gamma < ~4 / (T^2 |sigma|^2 Bbar^T P Bbar), with |sigma| >= 1
  and Bbar^T P Bbar = 0.47, 0.053, 1.69 for the paper's agents 1-3 (q = 1): about 2e6 at
  T = 1 ms (tests/test_laws_l1_adaptive.py measures it); the default 1e4 is 200 times below;
* the filter (4): exact ZOH of eta' = omega_c (r - eta) with r = -theta_hat+^T sigma held:
  eta+ = a eta + b r, a = exp(-omega_c T), b = -expm1(-omega_c T); u_ad = eta at the start of
  the period (strictly proper, as C(s) is);
* x_r, z_r (the thesis' reference model, exact ZOH) and z (z+ = z + T (y - mu)) exactly as
  Table 2.1's agent. The law broadcasts y_r = C x_r, as the thesis law does, so the network
  and its messages are the thesis' and the comparison is law against law.

**The L1-norm condition** (Hovakimyan and Cao eq. 2.12, Theorem 2.2.2): lambda = ||G||_L1 L < 1,
G(s) = (sI - A_f)^-1 Bbar (1 - C(s)), ||G||_L1 = max_i int_0^inf |g_i(t)| dt (the induced
infinity-norm), L the Lipschitz bound of theta^T sigma(x) in x for every theta the projection
allows: max_{||theta|| <= theta_max} ||theta_x||_1 = sqrt(n) theta_max (V per unit of state,
infinity-norm). It is computed at setup from the agent's OWN nominal model (A_f, Bbar) and the
settings; a setting that violates it is refused with a LawError naming lambda, ||G||_L1 and L
(``enforce_l1_condition=False`` keeps the law and records lambda in ``l1_condition``). Paper
scenario, theta_max = w_max = 2 V (L = sqrt(4) 2 = 4 V for the pendulum carts, sqrt(2) 2 = 2.83 V
for the bare cart), 10 Hz: lambda = 0.42, 0.10, 0.86 for agents 1-3; the default 25 Hz gives
lambda = 0.23, 0.06, 0.46; the tunables' worst corner (20 Hz, theta_max_scale 1.5) 0.40, 0.11, 0.80.

**Adaptation schedule** (context.adaptation.is_on(t), as the thesis law): while off, u_ad = 0,
theta_hat and the filter are frozen and the predictor is not run: it is re-initialized to the
measured xi each period, so that adaptation starts, as in the theory, from xi_hat(t_on) = xi(t_on).

Settings: ``adaptation_gain`` gamma (default 1e4; the unit of Gamma_W, V/s per unit of
sigma xi~^T P Bbar), ``filter_bandwidth_hz`` f_c (omega_c = 2 pi f_c; default 25 Hz),
``theta_max_scale`` (theta_max = k w_max, default 1), ``enforce_l1_condition`` (default true).
"""

from __future__ import annotations

import math
import numbers

import numpy as np
import scipy.linalg

from mjbench.control.agent_law import DistributedAdaptiveAgent, bias_and_state
from mjbench.control.design import reference_model_matrices
from mjbench.control.ordered import dot, matvec, norm, vecmat
from mjbench.laws.api import AgentContext, Command, Inputs, Law, LawError, LogField, Tunable

L1_FIELDS = (
    LogField("theta_hat", "V", "estimated parameters theta_hat (basis [1, x])", "n+1"),
    LogField("u_ad", "V", "the adaptive voltage u_ad = -C(s)[theta_hat^T sigma(x)] applied this period"),
    LogField("predictor_error", "SI", "||xi_hat - xi|| at the start of the period (mixed units, 2-norm)"),
    LogField("z", "m s", "distributed integrator state z_i (eq. 2.19)"),
    LogField("x_r", "SI", "reference-model state x_ri (eq. 2.6)", "n"),
    LogField("z_r", "m s", "reference-model integrator state z_ri (eq. 2.7)"),
)


def _setting(name: str, value, low: float = 0.0) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value) or not value > low:
        raise ValueError(f"{name} must be a finite number > {low:g}, got {value!r}")
    return float(value)


def l1_norm_of_G(A_f, Bbar, omega_c: float, horizon_s: float | None = None, dt: float = 1e-4) -> float:
    """||G||_L1 of G(s) = (sI - A_f)^-1 Bbar (1 - C(s)), C(s) = omega_c / (s + omega_c).

    Realization: states [xi; eta], eta' = -omega_c eta + omega_c v, xi' = A_f xi + Bbar (v - eta),
    so g(t) = [I 0] exp(A_G t) B_G with A_G = [[A_f, -Bbar], [0, -omega_c]], B_G = [Bbar; omega_c].
    Returns max_i int_0^H |g_i(t)| dt (trapezoid on a grid of dt, H = 20 / the slowest decay rate,
    where exp(-20) leaves nothing measurable). A_f must be Hurwitz."""
    A_f = np.asarray(A_f, dtype=float)
    b = np.asarray(Bbar, dtype=float).reshape(-1, 1)
    q = A_f.shape[0]
    A_G = np.block([[A_f, -b], [np.zeros((1, q)), -omega_c * np.ones((1, 1))]])
    B_G = np.vstack([b, [[omega_c]]])[:, 0]
    slowest = -float(np.max(np.linalg.eigvals(A_G).real))
    if not slowest > 0.0:
        raise ValueError("A_f is not Hurwitz: G(s) has no finite L1 norm")
    horizon = 20.0 / slowest if horizon_s is None else float(horizon_s)
    steps = int(math.ceil(horizon / dt))
    E = scipy.linalg.expm(A_G * dt)
    # g[k] = E^k B_G, k = 0..steps: the first CHUNK rows by recursion, then each next block of
    # CHUNK rows as the first block times (E^CHUNK)^j (a few hundred matrix products instead of
    # one Python step per row; the same samples to round-off)
    chunk = 512
    first = np.empty((chunk, q + 1))
    first[0] = B_G
    for k in range(1, chunk):
        first[k] = E @ first[k - 1]
    E_chunk = E @ np.linalg.matrix_power(E, chunk - 1)
    blocks, power = [], np.eye(q + 1)
    for _ in range(steps // chunk + 1):
        blocks.append(first @ power.T)
        power = E_chunk @ power
    g = np.vstack(blocks)[: steps + 1]
    a = np.abs(g[:, :q])
    return float(np.max(dt * (a.sum(axis=0) - 0.5 * (a[0] + a[-1]))))


class L1AdaptiveLaw(Law):
    """L1 adaptive augmentation of the nominal law on Table 2.1's extended state (module docstring).

    Settings:
        adaptation_gain: gamma of Gamma = gamma I (> 0; default 1e4).
        filter_bandwidth_hz: f_c of C(s) = omega_c / (s + omega_c), omega_c = 2 pi f_c (Hz, > 0;
            default 25; below the Nyquist frequency 1 / (2 T)).
        theta_max_scale: theta_max = k w_max, the projection bound (> 0; default 1).
        enforce_l1_condition: refuse a setting that violates lambda = ||G||_L1 L < 1 (default
            true); false keeps it and records lambda.
    """

    name = "l1_adaptive"
    summary = "L1 adaptive (Hovakimyan-Cao 2010): state predictor, fast projection adaptation, low-pass filter C(s)"
    fields = L1_FIELDS
    tunables = (
        Tunable("adaptation_gain", 1e3, 1e5, log=True, description="gamma of Gamma = gamma I (V/s per unit of sigma xi~'P Bbar)"),
        Tunable("filter_bandwidth_hz", 20.0, 100.0, log=True, description="f_c of the low-pass filter C(s) (Hz)"),
        # 1.5, not 2: at the range's corner (20 Hz, 1.5) lambda = 0.80 on the paper scenario's agent 3,
        # so no draw is refused there (at 20 Hz and 2, lambda = 1.07 would be)
        Tunable("theta_max_scale", 0.5, 1.5, log=True, description="the projection bound theta_max = k w_max (-)"),
    )
    adaptive = True

    def __init__(self, adaptation_gain: float = 1e4, filter_bandwidth_hz: float = 25.0, theta_max_scale: float = 1.0,
                 enforce_l1_condition: bool = True):
        self.adaptation_gain = _setting("adaptation_gain", adaptation_gain)
        self.filter_bandwidth_hz = _setting("filter_bandwidth_hz", filter_bandwidth_hz)
        self.theta_max_scale = _setting("theta_max_scale", theta_max_scale)
        if not isinstance(enforce_l1_condition, bool):
            raise ValueError(f"enforce_l1_condition must be true or false, got {enforce_l1_condition!r}")
        self.enforce_l1_condition = enforce_l1_condition
        self._settings = {"adaptation_gain": self.adaptation_gain, "filter_bandwidth_hz": self.filter_bandwidth_hz,
                          "theta_max_scale": self.theta_max_scale, "enforce_l1_condition": enforce_l1_condition}

    # --- set-up ------------------------------------------------------------------------

    def setup(self, context: AgentContext) -> None:
        self.context = context
        n, T = context.n_states, float(context.period_s)
        q = n + 1
        nyquist = 0.5 / T
        if not self.filter_bandwidth_hz < nyquist:
            raise LawError(f"law {self.name!r}, agent {context.name!r}: filter_bandwidth_hz = "
                           f"{self.filter_bandwidth_hz:g} Hz must be below the Nyquist frequency {nyquist:g} Hz")
        theta_max = self.theta_max_scale * float(context.w_max)
        Q = context.lyapunov_q_scale * np.eye(q)
        design = (context.A, context.B, context.C, context.K1, context.K2, self.adaptation_gain * np.eye(q), theta_max,
                  context.projection_epsilon)
        # Table 2.1's agent: the reference model (zoh) and z, P of A_f, and theta_hat in its W_hat
        self.agent = DistributedAdaptiveAgent.from_design(*design, Q=Q)
        # the predictor: the sampled-data closed loop (the "sampled_loop" step of the same design)
        loop = DistributedAdaptiveAgent.from_design(*design, Q=Q, reference_discretization="sampled_loop")
        Phi_s, Gam_s = loop._reference_step(T)
        A, B = np.asarray(context.A, dtype=float), np.asarray(context.B, dtype=float).reshape(n, 1)
        M = np.zeros((q, q))
        M[:n, :n], M[:n, n:] = A, B
        B_d = scipy.linalg.expm(M * T)[:n, n:]
        self.Phi_p = np.array(Phi_s)
        self.Gam_p = np.array(Gam_s[:, 0])
        self.G_b = np.concatenate([B_d[:, 0], [0.0]])
        omega_c = 2.0 * math.pi * self.filter_bandwidth_hz
        self.omega_c = omega_c
        self.filter_a = math.exp(-omega_c * T)
        self.filter_b = -math.expm1(-omega_c * T)
        # the L1-norm condition on the agent's own nominal model
        m = reference_model_matrices(context.A, context.B, context.C, context.K1, context.K2)
        self.g_l1_norm = l1_norm_of_G(m.A_f, m.Bbar, omega_c)
        self.lipschitz_bound = math.sqrt(n) * theta_max
        self.l1_condition = self.g_l1_norm * self.lipschitz_bound
        if self.enforce_l1_condition and not self.l1_condition < 1.0:
            raise LawError(
                f"law {self.name!r}, agent {context.name!r}: the L1-norm condition ||G||_L1 L < 1 fails: "
                f"||G||_L1 = {self.g_l1_norm:.4g} (filter_bandwidth_hz = {self.filter_bandwidth_hz:g}) times "
                f"L = sqrt(n) theta_max = {self.lipschitz_bound:.4g} V (theta_max_scale = {self.theta_max_scale:g}) "
                f"= {self.l1_condition:.4g}; raise filter_bandwidth_hz or lower theta_max_scale "
                f"(or enforce_l1_condition: false)")
        self._a = tuple(context.in_weights)
        self._k = context.leader_gain
        self.xi_hat = np.zeros(q)
        self.eta = 0.0
        self.u_ad = 0.0
        self.error_norm = 0.0
        self.active = False

    # --- the law -----------------------------------------------------------------------

    def adaptation_on(self, t: float) -> bool:
        return self.adaptive and self.context.adaptation.is_on(t)

    def initial_message(self) -> float:
        return self.agent.y_ref

    def step(self, inputs: Inputs) -> Command:
        agent = self.agent
        x = inputs.measurement
        on = self.adaptation_on(inputs.time_s)
        mu = agent.mu(inputs.neighbour_messages, inputs.leader_message, self._a, self._k)
        sigma = bias_and_state(x)
        xi = np.concatenate((np.asarray(x, dtype=float).reshape(-1), [agent.z]))
        if not (on and self.active):
            self.xi_hat = xi.copy()  # off, or the first period on: xi_hat = xi
        self.active = on
        e = xi - self.xi_hat  # xi - xi_hat = -xi~
        self.error_norm = norm(e)
        u_ad = self.eta if on else 0.0
        u = -dot(agent.K1[0], x) - float(agent.K2[0, 0]) * agent.z
        u = u + u_ad
        if on:
            # (3): Y = Gamma sigma (xi - xi_hat)^T P Bbar = -Gamma sigma xi~^T P Bbar, then Proj sub-steps
            e_PB = dot(vecmat(e, agent.P), agent.Bbar[:, 0])
            Y = matvec(agent.Gamma, sigma).reshape(-1, 1) * e_PB
            agent._advance_weights(self.context.period_s, Y)
            f_hat = dot(agent.W_hat[:, 0], sigma)  # theta_hat+^T sigma(x)
            # (2): the sampled-data predictor with the new theta_hat
            self.xi_hat = (matvec(self.Phi_p, self.xi_hat) + self.Gam_p * mu) + self.G_b * (u_ad + f_hat)
            # (4): eta+ = a eta + b (-theta_hat+^T sigma)
            self.eta = self.filter_a * self.eta + self.filter_b * -f_hat
        self.u_ad = u_ad
        reference = agent.y_ref
        agent.advance(self.context.period_s, x, inputs.neighbour_messages, inputs.leader_message, self._a, self._k,
                      False)  # x_r, z_r, z only
        return Command(u, agent.y_ref, reference)

    def log(self) -> dict:
        agent = self.agent
        return {
            "theta_hat": agent.W_hat[:, 0].copy(),
            "u_ad": self.u_ad,
            "predictor_error": self.error_norm,
            "z": agent.z,
            "x_r": agent.xr.copy(),
            "z_r": agent.zr,
        }

    # what the dispatchers read: ||theta_hat|| as the run's weight norm
    W_hat = property(lambda self: self.agent.W_hat)
    xr = property(lambda self: self.agent.xr)
    zr = property(lambda self: self.agent.zr)
    z = property(lambda self: self.agent.z)
    y_ref = property(lambda self: self.agent.y_ref)
