"""Reference implementation of thesis Table 2.1 for ONE agent (eq. 2.6-2.8, 2.17, 2.19, 2.20).

Readable rather than fast: one agent, numpy only, no MuJoCo. The agent uses only

* its own measured state ``x`` (n,) (m, rad, m/s, rad/s),
* the reference outputs ``y_rj`` (m) of its in-neighbours j in N_i, with weights ``a_ij``,
* the leader output ``y_0`` (m), and only if ``k_i = 1``.

It owns the states ``x_r`` (n,), ``z_r``, ``z`` (scalars, m s) and ``W_hat`` (s, 1) and sends
one message, :attr:`DistributedAdaptiveAgent.y_ref` = C x_r, to its out-neighbours.

Equations (l = m = 1): with mu = (sum_j a_ij y_rj + k_i y_0) / (d_i + k_i),

* reference model (2.6)-(2.8):  xi_r = [x_r; z_r],  xi_r' = A_f xi_r + B_f mu,  y_r = C x_r
  (z_r' = y_r - mu is eq. 2.7, since sum_j a_ij + k_i = d_i + k_i),
* distributed integrator (2.19): z' = y - mu, y = C x,
* control (2.17):               u = -K1 x - K2 z - W_hat^T sigma(x)   (V),
* weight update (2.20):         W_hat' = Proj_m(W_hat, Gamma sigma(x) xi~^T P Bbar),
                                 xi~ = [x - x_r; z - z_r], Gamma = Gamma_W also inside Proj.

Call order, each control period of length dt (the runner's job):

1. collect the messages ``y_ref`` of ALL agents (and y_0) at the start of the period;
2. ``u = agent.control(x, ...)``: u from the current states, apply it (held) for the period;
3. ``agent.advance(dt, x, ...)`` with the SAME measurement and messages: states move
   to the end of the period. Because every agent reads the messages of step 1, the
   order in which agents are advanced does not matter.

Discretization over one period (inputs mu, y, sigma held at their start-of-period values):

* reference model, ``reference_discretization="zoh"`` (default): exact zero-order-hold of
  the LTI system (2.6)-(2.7) with mu held, via scipy.linalg.expm of [[A_f, B_f], [0, 0]] dt
  (cached per dt). This is the continuous-time reference model sampled exactly.
* ``reference_discretization="sampled_loop"``: the reference model is the sampled-data
  closed loop the plant actually sees, x_r+ = A_d x_r + B_d (-K1 x_r - K2 z_r),
  z_r+ = z_r + dt (y_r - mu), (A_d, B_d) the exact ZOH of (A, B). With a nominal plant
  simulated by the exact ZOH and W_hat = 0 it reproduces the plant step for step
  (xi~ = 0 up to round-off); with "zoh" xi~ is O(dt) because the plant's u is held while
  the continuous reference model's feedback is not (Table 2.4 gains, 0.1 m leader step,
  1 kHz: |y - y_r| <= 8e-6 m, halving with dt).
* ``reference_time_scale`` s (default 1, the thesis): the reference model runs s times
  faster, xi_r' = s (A_f xi_r + B_f mu) (A_f and B_f are stored scaled, P solves the Lyapunov
  equation of s A_f, i.e. P = P_1 / s): the same steady state, every pole times s, and the
  discrete step over dt is the unscaled one over s dt. "zoh" only.
* z: z+ = z + dt (y - mu). Forward Euler, which is also exact for held y and mu.
* W_hat: forward Euler of W_hat' = Proj_m(W_hat, Y) with Y = Gamma sigma xi~^T P Bbar held
  at its start-of-period value. The projection is stiff in its boundary layer (thickness
  ~ eps W_max / 2; see :mod:`mjbench.control.projection`): a plain Euler step is accurate
  only if dt ||Y|| is well below eps W_max (= 0.02 with Table 2.4; at 1 kHz and
  Gamma_W ~ 400 that is |xi~^T P Bbar| below ~ 0.05), oscillates beyond and diverges for
  dt ||Y|| of ~ 20 eps W_max. So the period is split into
  ceil(dt max_j ||col_j Y|| / (weight_substep_fraction eps W_max)) equal Euler sub-steps
  (1 for small errors; at most ``max_weight_substeps``), Proj re-evaluated at each. Last,
  any column longer than W_max is scaled back to W_max: in continuous time f <= 1, i.e.
  ||col_j W_hat|| <= W_max, holds exactly, so this guard only removes Euler step error.

``adaptation_on=False`` drops u_ad from u and freezes W_hat (the thesis switched the
adaptive part on by hand, Sec. 2.6); turning it on later resumes from the frozen W_hat.
u is not saturated here; the runner applies the +/-10 V limit.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Literal

import numpy as np
import scipy.linalg

from mjbench.control.design import lyapunov_P, reference_model_matrices
from mjbench.control.gains import AgentGains
from mjbench.control.ordered import dot, matvec, vecmat
from mjbench.control.projection import proj_m

ReferenceDiscretization = Literal["zoh", "sampled_loop"]


def bias_and_state(x: np.ndarray) -> np.ndarray:
    """sigma(x) = [1, x_1, ..., x_n] (Table 2.4): [1, x, theta, xdot, thetadot] for a pendulum
    cart, [1, x, xdot] for the bare cart. Shape (n + 1,)."""
    x = np.asarray(x, dtype=float).reshape(-1)
    return np.concatenate(([1.0], x))


def check_reference_time_scale(scale, reference_discretization: str = "zoh") -> float:
    """The reference model's time scale s as a float: finite and > 0, and 1 with "sampled_loop"."""
    if isinstance(scale, bool) or not isinstance(scale, (int, float, np.floating, np.integer)) \
            or not np.isfinite(scale) or not scale > 0.0:
        raise ValueError(f"reference_time_scale must be a finite number > 0, got {scale!r}")
    scale = float(scale)
    if scale != 1.0 and reference_discretization == "sampled_loop":
        raise ValueError(f"reference_time_scale = {scale:g} needs reference_discretization 'zoh': 'sampled_loop' "
                         "rebuilds the reference loop from K1 and the plant and cannot be time-scaled")
    return scale


class DistributedAdaptiveAgent:
    """One agent of Table 2.1 with its reference model, integrator and adaptive weights.

    Args:
        A_m: A - B K1, (n, n) (eq. 2.6).
        B_m: -B K2, (n, 1).
        C: (1, n) output matrix (cart position, m).
        K1: (1, n) state gain (V per state unit); K2: (1, 1) integrator gain (V / (m s)).
        P: (n+1, n+1) Lyapunov solution of A_f^T P + P A_f = -Q.
        Bbar: (n+1, 1) = [B; 0].
        Gamma: (s, s) adaptive gain Gamma_W (also the Gamma inside Proj).
        eps: projection tolerance epsilon_theta (-).
        W_max: projection norm bound on each column of W_hat.
        basis: sigma, maps x (n,) to (s,); default :func:`bias_and_state`.
        reference_discretization: "zoh" or "sampled_loop" (module docstring).
        weight_substep_fraction: W_hat Euler sub-steps keep dt_sub ||col_j Y|| below this
            fraction of eps W_max (module docstring).
        max_weight_substeps: upper limit on the sub-steps per period.
        reference_time_scale: s > 0, the reference model runs s times faster,
            xi_r' = s (A_f xi_r + B_f mu): the same steady state, every pole times s (the
            ``thesis`` law's tunable setting). ``P`` is taken as given: build with
            :meth:`from_design` to get P for s A_f. Only with ``"zoh"`` (``"sampled_loop"``
            rebuilds the loop from K1 and cannot be time-scaled; s != 1 is then a ValueError).

    The initial state is zero; see :meth:`reset`.
    """

    def __init__(
        self,
        A_m,
        B_m,
        C,
        K1,
        K2,
        P,
        Bbar,
        Gamma,
        eps: float,
        W_max: float,
        basis: Callable[[np.ndarray], np.ndarray] = bias_and_state,
        reference_discretization: ReferenceDiscretization = "zoh",
        weight_substep_fraction: float = 0.25,
        max_weight_substeps: int = 1000,
        reference_time_scale: float = 1.0,
    ) -> None:
        self.A_m = np.array(A_m, dtype=float)
        n = self.A_m.shape[0]
        self.B_m = np.array(B_m, dtype=float).reshape(n, 1)
        self.C = np.array(C, dtype=float).reshape(1, n)
        self.K1 = np.array(K1, dtype=float).reshape(1, n)
        self.K2 = np.array(K2, dtype=float).reshape(1, 1)
        self.P = np.array(P, dtype=float).reshape(n + 1, n + 1)
        self.Bbar = np.array(Bbar, dtype=float).reshape(n + 1, 1)
        self.Gamma = np.array(Gamma, dtype=float)
        self.eps = float(eps)
        self.W_max = float(W_max)
        self.basis = basis
        if reference_discretization not in ("zoh", "sampled_loop"):
            raise ValueError(
                f"reference_discretization must be 'zoh' or 'sampled_loop', got {reference_discretization!r}"
            )
        self.reference_discretization: ReferenceDiscretization = reference_discretization
        self.reference_time_scale = check_reference_time_scale(reference_time_scale, reference_discretization)
        if not weight_substep_fraction > 0.0 or int(max_weight_substeps) < 1:
            raise ValueError("weight_substep_fraction must be > 0 and max_weight_substeps >= 1")
        self.weight_substep_fraction = float(weight_substep_fraction)
        self.max_weight_substeps = int(max_weight_substeps)
        s = np.asarray(basis(np.zeros(n))).reshape(-1).size
        if self.Gamma.shape != (s, s):
            raise ValueError(f"Gamma must be ({s}, {s}) to match the basis, got {self.Gamma.shape}")
        self.n_states = n
        self.n_basis = s
        # xi_r' = s (A_f xi_r + B_f mu); s = 1 (the thesis) leaves both bit for bit (x * 1.0 == x)
        scale = self.reference_time_scale
        self.A_f = scale * np.block([[self.A_m, self.B_m], [self.C, np.zeros((1, 1))]])
        self.B_f = scale * np.vstack([np.zeros((n, 1)), -np.eye(1)])
        self._discrete_cache: dict[float, tuple[np.ndarray, np.ndarray]] = {}
        self.reset()

    # --- construction helpers ----------------------------------------------------------

    @classmethod
    def from_design(
        cls,
        A,
        B,
        C,
        K1,
        K2,
        Gamma_W,
        W_max: float,
        eps: float,
        Q: np.ndarray | None = None,
        basis: Callable[[np.ndarray], np.ndarray] = bias_and_state,
        reference_discretization: ReferenceDiscretization = "zoh",
        reference_time_scale: float = 1.0,
    ) -> DistributedAdaptiveAgent:
        """Build from the design model (A (n, n), B (n, 1), C (1, n)) and gains; P from Q (default I).

        With ``reference_time_scale`` s, P solves (s A_f)^T P + P (s A_f) = -Q (so P = P_1 / s)."""
        scale = check_reference_time_scale(reference_time_scale, reference_discretization)
        m = reference_model_matrices(A, B, C, K1, K2)
        P = lyapunov_P(scale * m.A_f, Q)
        return cls(m.A_m, m.B_m, m.C, K1, K2, P, m.Bbar, Gamma_W, eps, W_max, basis, reference_discretization,
                   reference_time_scale=scale)

    @classmethod
    def from_gains(
        cls, A, B, C, gains: AgentGains, reference_discretization: ReferenceDiscretization = "zoh"
    ) -> DistributedAdaptiveAgent:
        """Build from the design model and a Table 2.4 row (:mod:`mjbench.control.gains`), Q = I."""
        return cls.from_design(
            A, B, C, gains.K1, gains.K2, gains.Gamma_W, gains.w_max, gains.eps,
            reference_discretization=reference_discretization,
        )

    # --- state -------------------------------------------------------------------------

    def reset(self, xr=None, zr: float = 0.0, z: float = 0.0, W_hat=None) -> None:
        """Set the states (defaults: zero). xr (n,), zr and z scalars (m s), W_hat (s, 1)."""
        n, s = self.n_states, self.n_basis
        self.xr = np.zeros(n) if xr is None else np.array(xr, dtype=float).reshape(n)
        self.zr = float(zr)
        self.z = float(z)
        self.W_hat = np.zeros((s, 1)) if W_hat is None else np.array(W_hat, dtype=float).reshape(s, 1)

    @property
    def y_ref(self) -> float:
        """y_ri = C x_ri (m), the message this agent sends to its out-neighbours (eq. 2.8)."""
        return dot(self.C[0], self.xr)

    def sigma(self, x) -> np.ndarray:
        """The basis sigma(x), shape (s,)."""
        return np.asarray(self.basis(np.asarray(x, dtype=float).reshape(-1)), dtype=float).reshape(-1)

    def xi_tilde(self, x) -> np.ndarray:
        """xi~ = [x - x_r; z - z_r], shape (n + 1,)."""
        return np.concatenate((np.asarray(x, dtype=float).reshape(-1) - self.xr, [self.z - self.zr]))

    @staticmethod
    def mu(y_neighbours_ref: Sequence[float], y0: float | None, a_weights: Sequence[float], k_i: int) -> float:
        """mu_i = (sum_j a_ij y_rj + k_i y_0) / (d_i + k_i) (below eq. 2.10), in m.

        Raises:
            ValueError: mismatched lengths, k_i not in {0, 1}, y_0 missing with k_i = 1 or
                given with k_i = 0 (an agent without a leader link must not see y_0),
                or d_i + k_i = 0.
        """
        if len(y_neighbours_ref) != len(a_weights):
            raise ValueError(
                f"{len(y_neighbours_ref)} neighbour outputs y_rj but {len(a_weights)} weights a_ij"
            )
        if k_i not in (0, 1):
            raise ValueError(f"k_i must be 0 or 1, got {k_i}")
        if k_i == 1 and y0 is None:
            raise ValueError("k_i = 1 (leader-connected) needs the leader output y0")
        if k_i == 0 and y0 is not None:
            raise ValueError("k_i = 0: this agent has no leader link and must not be given y0 (pass None)")
        a = np.asarray(a_weights, dtype=float)
        total = float(a.sum()) + k_i
        if total <= 0.0:
            raise ValueError("d_i + k_i = 0: the agent receives from nobody")
        acc = dot(a, y_neighbours_ref) if a.size else 0.0
        if k_i:
            acc += float(y0)  # type: ignore[arg-type]
        return acc / total

    # --- the law -----------------------------------------------------------------------

    def control(
        self,
        x_measured,
        y_neighbours_ref: Sequence[float],
        y0: float | None,
        a_weights: Sequence[float],
        k_i: int,
        adaptation_on: bool,
    ) -> float:
        """u = -K1 x - K2 z - W_hat^T sigma(x) (eq. 2.17), in V, from the current states.

        u does not depend on the messages; they are validated (as in :meth:`mu`) so that
        :meth:`control` and :meth:`advance` take one argument list. With
        ``adaptation_on=False`` u = u_n = -K1 x - K2 z.
        """
        self.mu(y_neighbours_ref, y0, a_weights, k_i)
        x = np.asarray(x_measured, dtype=float).reshape(-1)
        u = -dot(self.K1[0], x) - float(self.K2[0, 0]) * self.z
        if adaptation_on:
            u -= dot(self.W_hat[:, 0], self.sigma(x))
        return u

    def weight_update_input(self, x_measured) -> np.ndarray:
        """Y = Gamma sigma(x) xi~^T P Bbar, the unprojected rate of eq. 2.20, shape (s, 1)."""
        x = np.asarray(x_measured, dtype=float).reshape(-1)
        e_PB = dot(vecmat(self.xi_tilde(x), self.P), self.Bbar[:, 0])  # xi~^T P Bbar (scalar, m = 1)
        return matvec(self.Gamma, self.sigma(x)).reshape(-1, 1) * e_PB

    def weight_rate(self, x_measured) -> np.ndarray:
        """W_hat' = Proj_m(W_hat, Y) of eq. 2.20 at the current states, shape (s, 1)."""
        return proj_m(self.W_hat, self.weight_update_input(x_measured), self.Gamma, self.W_max, self.eps)

    def _advance_weights(self, dt: float, Y: np.ndarray) -> None:
        """Sub-stepped forward Euler of W_hat' = Proj_m(W_hat, Y), Y held; then the W_max guard."""
        step_size = dt * float(np.max(np.linalg.norm(Y, axis=0)))
        n_sub = int(np.ceil(step_size / (self.weight_substep_fraction * self.eps * self.W_max)))
        n_sub = min(max(n_sub, 1), self.max_weight_substeps)
        h = dt / n_sub
        W = self.W_hat
        for _ in range(n_sub):
            W = W + h * proj_m(W, Y, self.Gamma, self.W_max, self.eps)
        norms = np.linalg.norm(W, axis=0)
        too_long = norms > self.W_max
        if np.any(too_long):
            W = W.copy()
            W[:, too_long] *= self.W_max / norms[too_long]
        self.W_hat = W

    def _reference_step(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """(Phi (n+1, n+1), Gam (n+1, 1)) with xi_r+ = Phi xi_r + Gam mu over one period dt."""
        if dt not in self._discrete_cache:
            n = self.n_states
            if self.reference_discretization == "zoh":
                M = np.zeros((n + 2, n + 2))
                M[: n + 1, : n + 1] = self.A_f
                M[: n + 1, n + 1 :] = self.B_f
                E = scipy.linalg.expm(M * dt)
                Phi, Gam = E[: n + 1, : n + 1], E[: n + 1, n + 1 :]
            else:
                B = self.Bbar[:n]
                A = self.A_m + B @ self.K1
                M = np.zeros((n + 1, n + 1))
                M[:n, :n] = A
                M[:n, n:] = B
                E = scipy.linalg.expm(M * dt)
                A_d, B_d = E[:n, :n], E[:n, n:]
                Phi = np.block([[A_d - B_d @ self.K1, -B_d @ self.K2], [dt * self.C, np.ones((1, 1))]])
                Gam = np.vstack([np.zeros((n, 1)), [[-dt]]])
            self._discrete_cache[dt] = (Phi, Gam)
        return self._discrete_cache[dt]

    def advance(
        self,
        dt: float,
        x_measured,
        y_neighbours_ref: Sequence[float],
        y0: float | None,
        a_weights: Sequence[float],
        k_i: int,
        adaptation_on: bool,
    ) -> None:
        """Move x_r, z_r (2.6)-(2.7), z (2.19) and W_hat (2.20) over one period dt (s).

        All rates use the start-of-period states, measurement and messages (call
        :meth:`control` first with the same arguments; see the module docstring).
        """
        if not dt > 0.0:
            raise ValueError(f"dt must be > 0, got {dt}")
        mu = self.mu(y_neighbours_ref, y0, a_weights, k_i)
        x = np.asarray(x_measured, dtype=float).reshape(-1)
        Y = self.weight_update_input(x) if adaptation_on else None
        y = dot(self.C[0], x)
        Phi, Gam = self._reference_step(float(dt))
        xi_r = matvec(Phi, np.concatenate((self.xr, [self.zr]))) + Gam[:, 0] * mu
        self.xr = xi_r[: self.n_states].copy()
        self.zr = float(xi_r[-1])
        self.z += dt * (y - mu)
        if Y is not None:
            self._advance_weights(float(dt), Y)
