"""Design-time checks of one agent's reference model and of the network (thesis Sec. 2.3-2.4).

For agent i with design model (A, B, C), A (n, n), B (n, 1), C (1, n) (input V, output m)
and nominal gains K1 (1, n), K2 (1, 1):

* eq. 2.6:        A_m = A - B K1 (n, n),  B_m = -B K2 (n, 1)
* eq. 2.10-2.12:  A_f = [[A_m, B_m], [C, 0]] (n+1, n+1),  B_f = [0; -I] (n+1, 1),
                  C_f = [C, 0] (1, n+1),  Bbar = [B; 0] (n+1, 1).
                  A_f = Abar - Bbar Kbar with Abar = [[A, 0], [C, 0]], Kbar = [K1, K2].
* eq. 2.13-2.14:  gamma_i = sup_w |C_f (j w I - A_f)^-1 B_f|, the H-infinity norm from mu_i
                  to y_ri (dimensionless: m/m). With integral action g_i(0) = 1, so gamma_i >= 1.
* Table 2.1:      A_f^T P + P A_f = -Q, Q = I in the thesis.
* Assumption 5:   A_m and C A_m^-1 B_m nonsingular.
* Assumption 6:   (A, B) stabilizable (PBH test on the eigenvalues with Re >= 0).
* Assumption 7:   rank [[A, B], [C, 0]] = n + l  (l = 1 output).
* Remark 2 (2.15): gamma_i rho(F A) < 1 for every agent, with A_f Hurwitz and Assumption 4,
                  implies the coupled reference models are Hurwitz (Remark 1).

:func:`check_agent` and :func:`check_network` return frozen reports with ``violations()``
(human-readable strings, empty when all checks pass) and ``to_dict()`` (JSON-safe).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from mjbench.control.graph import CommunicationGraph

_HURWITZ_MARGIN = 1e-9
"""An eigenvalue counts as stable if Re(lambda) < -_HURWITZ_MARGIN (1/s)."""


def _as_row(K: np.ndarray | Sequence[float], n: int, what: str) -> np.ndarray:
    K = np.asarray(K, dtype=float).reshape(1, -1)
    if K.shape != (1, n):
        raise ValueError(f"{what} must have {n} entries (shape (1, {n})), got shape {K.shape}")
    return K


def _check_plant(A: np.ndarray, B: np.ndarray, C: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    C = np.asarray(C, dtype=float)
    n = A.shape[0]
    if A.shape != (n, n) or B.shape != (n, 1) or C.shape != (1, n):
        raise ValueError(f"expected A (n, n), B (n, 1), C (1, n); got {A.shape}, {B.shape}, {C.shape}")
    return A, B, C


def is_hurwitz(M: np.ndarray, margin: float = _HURWITZ_MARGIN) -> bool:
    """True if every eigenvalue of the square matrix M has Re < -margin."""
    return bool(np.max(np.linalg.eigvals(M).real) < -margin)


# --- matrices of eq. 2.6 and 2.10-2.12 ----------------------------------------------------


@dataclass(frozen=True)
class ReferenceModelMatrices:
    """The matrices of one agent's reference model (eq. 2.6, 2.10-2.12).

    Attributes:
        A_m: A - B K1, (n, n), 1/s.
        B_m: -B K2, (n, 1).
        C: output matrix, (1, n).
        A_f: [[A_m, B_m], [C, 0]], (n+1, n+1).
        B_f: [0; -1], (n+1, 1), input mu_i (m).
        C_f: [C, 0], (1, n+1), output y_ri (m).
        Bbar: [B; 0], (n+1, 1), the matched-input direction in the error dynamics.
    """

    A_m: np.ndarray
    B_m: np.ndarray
    C: np.ndarray
    A_f: np.ndarray
    B_f: np.ndarray
    C_f: np.ndarray
    Bbar: np.ndarray

    @property
    def n_states(self) -> int:
        """n, the plant order."""
        return self.A_m.shape[0]


def reference_model_matrices(A, B, C, K1, K2) -> ReferenceModelMatrices:
    """Build A_m, B_m (eq. 2.6) and A_f, B_f, C_f (eq. 2.10-2.12), Bbar (eq. 2.20).

    Args:
        A: (n, n), B: (n, 1), C: (1, n): the design model (eq. 2.21-2.24).
        K1: (1, n) or n numbers, state feedback gain (V per state unit).
        K2: (1, 1) or a number, integrator gain (V per m s).
    """
    A, B, C = _check_plant(A, B, C)
    n = A.shape[0]
    K1 = _as_row(K1, n, "K1")
    K2 = _as_row(K2, 1, "K2")
    A_m = A - B @ K1
    B_m = -B @ K2
    A_f = np.block([[A_m, B_m], [C, np.zeros((1, 1))]])
    B_f = np.vstack([np.zeros((n, 1)), -np.eye(1)])
    C_f = np.hstack([C, np.zeros((1, 1))])
    Bbar = np.vstack([B, np.zeros((1, 1))])
    return ReferenceModelMatrices(A_m=A_m, B_m=B_m, C=C, A_f=A_f, B_f=B_f, C_f=C_f, Bbar=Bbar)


# --- Lyapunov equation (Table 2.1) -------------------------------------------------------


def lyapunov_P(A_f: np.ndarray, Q: np.ndarray | None = None) -> np.ndarray:
    """Solve A_f^T P + P A_f = -Q for P (Table 2.1; Q = I by default, as in the thesis).

    Args:
        A_f: (n+1, n+1), must be Hurwitz for P to be positive definite.
        Q: (n+1, n+1) symmetric positive definite, default identity.

    Returns:
        P (n+1, n+1), symmetrized.

    Raises:
        ValueError: if A_f is not Hurwitz (then no positive-definite P exists).
    """
    A_f = np.asarray(A_f, dtype=float)
    Q = np.eye(A_f.shape[0]) if Q is None else np.asarray(Q, dtype=float)
    if not is_hurwitz(A_f):
        raise ValueError("A_f is not Hurwitz: A_f^T P + P A_f = -Q has no positive-definite solution")
    # scipy solves a X + X a^H = q; with a = A_f^T, q = -Q this is our equation.
    P = scipy.linalg.solve_continuous_lyapunov(A_f.T, -Q)
    return 0.5 * (P + P.T)


# --- H-infinity norm (eq. 2.13-2.14) ----------------------------------------------------


def _sigma_max(A: np.ndarray, B: np.ndarray, C: np.ndarray, w: float) -> float:
    G = C @ np.linalg.solve(1j * w * np.eye(A.shape[0]) - A, B)
    return float(np.linalg.norm(G, 2))


def _sigma_max_many(A: np.ndarray, B: np.ndarray, C: np.ndarray, ws) -> list[float]:
    """:func:`_sigma_max` at many frequencies in one batched solve and SVD (LAPACK solves each
    matrix of the batch on its own: the same numbers, tested)."""
    ws = np.asarray(ws, dtype=float)
    M = 1j * ws[:, None, None] * np.eye(A.shape[0])[None] - A[None]
    G = C[None] @ np.linalg.solve(M, np.broadcast_to(B, (ws.size, *B.shape)))
    return [float(v) for v in np.linalg.norm(G, 2, axis=(1, 2))]


def hinf_norm_and_peak(A_f, B_f, C_f, rtol: float = 1e-10, max_iter: int = 100) -> tuple[float, float]:
    """gamma = sup_w ||C_f (j w I - A_f)^-1 B_f||_2 and a frequency where it is attained.

    Boyd-Balakrishnan / Bruinsma-Steinbuch level-set iteration: gamma is a singular value
    of G(j w) iff the Hamiltonian H(gamma) = [[A, B B^T / gamma], [-C^T C / gamma, -A^T]]
    has the eigenvalue j w. Start from the best of w = 0, the modal frequencies and a
    coarse grid; repeatedly evaluate G at the midpoints of the imaginary-axis eigenvalues
    of H((1 + 2 rtol) gamma_lb) until there are none. The returned gamma is a lower
    bound attained at the returned w, within a relative 2 rtol of the true norm.

    Args:
        A_f: (n, n) Hurwitz; B_f: (n, m); C_f: (p, n). D = 0 is assumed (true for eq. 2.13).
        rtol: relative accuracy.

    Returns:
        (gamma, w_peak): gamma (dimensionless for eq. 2.13), w_peak (rad/s, >= 0).
        (inf, nan) if A_f is not Hurwitz.
    """
    A = np.asarray(A_f, dtype=float)
    B = np.asarray(B_f, dtype=float)
    C = np.asarray(C_f, dtype=float)
    lam = np.linalg.eigvals(A)
    if np.max(lam.real) >= -_HURWITZ_MARGIN:
        return math.inf, math.nan
    candidates = [0.0, *np.abs(lam.imag), *np.abs(lam)]
    scale = max(float(np.max(np.abs(lam))), 1e-6)
    candidates += list(np.logspace(np.log10(scale) - 5.0, np.log10(scale) + 2.0, 200))
    values = _sigma_max_many(A, B, C, candidates)
    best = int(np.argmax(values))
    gamma_lb, w_peak = values[best], float(candidates[best])
    if gamma_lb == 0.0:
        return 0.0, 0.0
    for _ in range(max_iter):
        gamma = (1.0 + 2.0 * rtol) * gamma_lb
        H = np.block([[A, (B @ B.T) / gamma], [-(C.T @ C) / gamma, -A.T]])
        ev = np.linalg.eigvals(H)
        on_axis = np.sort(ev[np.abs(ev.real) <= 1e-8 * np.maximum(1.0, np.abs(ev))].imag)
        if on_axis.size == 0:
            return float(gamma_lb), abs(w_peak)
        mids = 0.5 * (on_axis[:-1] + on_axis[1:]) if on_axis.size > 1 else on_axis
        improved = False
        for w in mids:
            s = _sigma_max(A, B, C, float(w))
            if s > gamma_lb:
                gamma_lb, w_peak, improved = s, float(w), True
        if not improved:
            # Eigenvalues on the axis but no better midpoint: rounding at the peak itself.
            return float(gamma_lb), abs(w_peak)
    return float(gamma_lb), abs(w_peak)  # pragma: no cover - max_iter is generous


def hinf_norm(A_f, B_f, C_f, rtol: float = 1e-10) -> float:
    """gamma_i of eq. 2.14 (see :func:`hinf_norm_and_peak`); inf if A_f is not Hurwitz."""
    return hinf_norm_and_peak(A_f, B_f, C_f, rtol=rtol)[0]


# --- LQR design of K1, K2 -------------------------------------------------------------


def lqr_gains(A, B, C, Q, R) -> tuple[np.ndarray, np.ndarray]:
    """LQR on the integrator-augmented system of eq. 2.10 (the thesis' design route, Sec. 2.6).

    Abar = [[A, 0], [C, 0]] (n+1, n+1), Bbar = [B; 0]; solve the continuous ARE
    Abar^T S + S Abar - S Bbar R^-1 Bbar^T S + Q = 0 and set Kbar = R^-1 Bbar^T S = [K1, K2],
    so that Abar - Bbar Kbar = A_f of eq. 2.11 is Hurwitz.

    Args:
        A (n, n), B (n, 1), C (1, n): design model.
        Q: (n+1, n+1) positive semidefinite state weight (last entry weighs the integrator z).
        R: (1, 1) or a positive number, input weight (1/V^2).

    Returns:
        (K1 (1, n), K2 (1, 1)).
    """
    A, B, C = _check_plant(A, B, C)
    n = A.shape[0]
    Abar = np.block([[A, np.zeros((n, 1))], [C, np.zeros((1, 1))]])
    Bbar = np.vstack([B, np.zeros((1, 1))])
    Q = np.asarray(Q, dtype=float)
    R = np.atleast_2d(np.asarray(R, dtype=float))
    if Q.shape != (n + 1, n + 1):
        raise ValueError(f"Q must be ({n + 1}, {n + 1}) for the augmented system, got {Q.shape}")
    S = scipy.linalg.solve_continuous_are(Abar, Bbar, Q, R)
    Kbar = np.linalg.solve(R, Bbar.T @ S)
    return Kbar[:, :n].copy(), Kbar[:, n:].copy()


# --- assumption checks -------------------------------------------------------------------


def _smallest_singular_value(M: np.ndarray) -> float:
    return float(np.linalg.svd(np.atleast_2d(M), compute_uv=False).min())


def _rank(M: np.ndarray) -> int:
    return int(np.linalg.matrix_rank(M))


def is_stabilizable(A: np.ndarray, B: np.ndarray) -> bool:
    """PBH test: rank [lambda I - A, B] = n for every eigenvalue lambda of A with Re >= 0."""
    n = A.shape[0]
    for lam in np.linalg.eigvals(A):
        if lam.real >= -_HURWITZ_MARGIN:
            M = np.hstack([lam * np.eye(n) - A, B.astype(complex)])
            if _rank(M) < n:
                return False
    return True


def _complex_list(values: np.ndarray) -> list[list[float]]:
    return [[float(v.real), float(v.imag)] for v in values]


def _json_float(x: float) -> float | None | str:
    if math.isnan(x):
        return None
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return float(x)


@dataclass(frozen=True)
class AgentDesignReport:
    """Results of every single-agent check (eq. 2.6-2.15, Assumptions 5-7).

    Attributes:
        name: agent name.
        n_states: plant order n.
        A_f_eigenvalues: eigenvalues of A_f (1/s), sorted by real part, descending
            (the first is the slowest / least stable).
        A_f_hurwitz: all Re < 0.
        gamma: gamma_i of eq. 2.14 (inf if A_f is not Hurwitz).
        gamma_peak_rad_s: a frequency where gamma_i is attained (rad/s).
        A_m_min_singular_value: smallest singular value of A_m (Assumption 5).
        dc_gain_C_Am_inv_Bm: the scalar C A_m^-1 B_m (Assumption 5); nan if A_m singular.
        assumption5: A_m and C A_m^-1 B_m nonsingular.
        assumption6: (A, B) stabilizable.
        assumption7: rank [[A, B], [C, 0]] = n + 1.
        P_min_eigenvalue: smallest eigenvalue of the Lyapunov solution P (Q = I); nan if none.
    """

    name: str
    n_states: int
    A_f_eigenvalues: tuple[complex, ...]
    A_f_hurwitz: bool
    gamma: float
    gamma_peak_rad_s: float
    A_m_min_singular_value: float
    dc_gain_C_Am_inv_Bm: float
    assumption5: bool
    assumption6: bool
    assumption7: bool
    P_min_eigenvalue: float

    @property
    def slowest_eigenvalue(self) -> complex:
        """The eigenvalue of A_f with the largest real part (1/s)."""
        return self.A_f_eigenvalues[0]

    def violations(self) -> list[str]:
        """Human-readable failed checks; empty if the agent's design is admissible."""
        out = []
        if not self.A_f_hurwitz:
            lam = self.slowest_eigenvalue
            out.append(
                f"agent {self.name}: A_f is not Hurwitz (eigenvalue {lam.real:.4g}{lam.imag:+.4g}j 1/s); "
                "eq. 2.11 requires every A_fi Hurwitz"
            )
        if not self.assumption5:
            out.append(
                f"agent {self.name}: Assumption 5 fails (smallest singular value of A_m "
                f"{self.A_m_min_singular_value:.3g}, C A_m^-1 B_m = {self.dc_gain_C_Am_inv_Bm:.3g})"
            )
        if not self.assumption6:
            out.append(f"agent {self.name}: Assumption 6 fails ((A, B) is not stabilizable)")
        if not self.assumption7:
            out.append(f"agent {self.name}: Assumption 7 fails (rank [[A, B], [C, 0]] < n + 1)")
        return out

    def to_dict(self) -> dict:
        """JSON-safe dictionary (complex numbers as [re, im], inf as the string "inf")."""
        return {
            "name": self.name,
            "n_states": self.n_states,
            "A_f_eigenvalues": _complex_list(np.array(self.A_f_eigenvalues)),
            "A_f_hurwitz": self.A_f_hurwitz,
            "gamma": _json_float(self.gamma),
            "gamma_peak_rad_s": _json_float(self.gamma_peak_rad_s),
            "A_m_min_singular_value": _json_float(self.A_m_min_singular_value),
            "dc_gain_C_Am_inv_Bm": _json_float(self.dc_gain_C_Am_inv_Bm),
            "assumption5": self.assumption5,
            "assumption6": self.assumption6,
            "assumption7": self.assumption7,
            "P_min_eigenvalue": _json_float(self.P_min_eigenvalue),
            "violations": self.violations(),
        }


def check_agent(name: str, A, B, C, K1, K2, Q: np.ndarray | None = None) -> AgentDesignReport:
    """Run the single-agent checks of Sec. 2.3-2.4 on design model (A, B, C) and gains K1, K2.

    Args:
        name: agent name for the messages.
        A (n, n), B (n, 1), C (1, n): design model; K1 (1, n), K2 (1, 1): nominal gains.
        Q: Lyapunov weight (n+1, n+1), default I (thesis).
    """
    A, B, C = _check_plant(A, B, C)
    n = A.shape[0]
    m = reference_model_matrices(A, B, C, K1, K2)
    lam = np.linalg.eigvals(m.A_f)
    lam = lam[np.lexsort((lam.imag, -lam.real))]
    hurwitz = bool(lam.real.max() < -_HURWITZ_MARGIN)
    gamma, w_peak = hinf_norm_and_peak(m.A_f, m.B_f, m.C_f)
    smin_Am = _smallest_singular_value(m.A_m)
    if smin_Am > 1e-12 * max(1.0, float(np.linalg.norm(m.A_m, 2))):
        dc = float((m.C @ np.linalg.solve(m.A_m, m.B_m))[0, 0])
        a5 = abs(dc) > 1e-12
    else:
        dc, a5 = math.nan, False
    a6 = is_stabilizable(A, B)
    a7 = _rank(np.block([[A, B], [C, np.zeros((1, 1))]])) == n + 1
    p_min = math.nan
    if hurwitz:
        p_min = float(np.linalg.eigvalsh(lyapunov_P(m.A_f, Q)).min())
    return AgentDesignReport(
        name=str(name),
        n_states=n,
        A_f_eigenvalues=tuple(complex(v) for v in lam),
        A_f_hurwitz=hurwitz,
        gamma=float(gamma),
        gamma_peak_rad_s=float(w_peak),
        A_m_min_singular_value=smin_Am,
        dc_gain_C_Am_inv_Bm=dc,
        assumption5=bool(a5),
        assumption6=bool(a6),
        assumption7=bool(a7),
        P_min_eigenvalue=p_min,
    )


# --- the network ----------------------------------------------------------------------


def coupled_reference_matrix(graph: CommunicationGraph, models: Mapping[str, ReferenceModelMatrices]) -> np.ndarray:
    """The closed-loop matrix of all reference models together (Remark 1).

    With xi_r = [xi_r1; ...; xi_rN] and mu = F (A y_r + k y_0) (eq. 2.10),
    xi_r' = (blkdiag(A_fi) + blkdiag(B_fi) F A blkdiag(C_fi)) xi_r + (terms in y_0).

    Args:
        graph: the communication graph; ``models`` must have one entry per ``graph.names``.
        models: reference model matrices per agent name.

    Returns:
        (sum(n_i + 1), sum(n_i + 1)) matrix, 1/s.
    """
    missing = [n for n in graph.names if n not in models]
    if missing:
        raise ValueError(f"no reference model for agents {missing}")
    mats = [models[n] for n in graph.names]
    Af = scipy.linalg.block_diag(*[m.A_f for m in mats])
    Bf = scipy.linalg.block_diag(*[m.B_f for m in mats])
    Cf = scipy.linalg.block_diag(*[m.C_f for m in mats])
    return Af + Bf @ (graph.F @ graph.adjacency) @ Cf


@dataclass(frozen=True)
class NetworkDesignReport:
    """The network-level checks: Assumption 4, condition (2.15), and the coupled matrix.

    Attributes:
        graph: the graph as a JSON-safe dict (see CommunicationGraph.to_dict).
        agents: one AgentDesignReport per agent, in graph order.
        rho_FA: spectral radius of F A.
        assumption4: every agent reachable from the leader.
        unreachable: agents the leader cannot reach.
        coupled_slowest_eigenvalue: eigenvalue with the largest real part of the coupled
            reference-model matrix (1/s); Remark 1 needs it in the open left half plane.
    """

    graph: dict
    agents: tuple[AgentDesignReport, ...]
    rho_FA: float
    assumption4: bool
    unreachable: tuple[str, ...]
    coupled_slowest_eigenvalue: complex

    def condition_2_15(self) -> dict[str, float]:
        """gamma_i rho(F A) per agent (must be < 1)."""
        return {a.name: a.gamma * self.rho_FA if self.rho_FA > 0.0 else 0.0 for a in self.agents}

    @property
    def coupled_hurwitz(self) -> bool:
        """The coupled reference models are Hurwitz (what Remark 2 guarantees)."""
        return bool(self.coupled_slowest_eigenvalue.real < -_HURWITZ_MARGIN)

    def violations(self) -> list[str]:
        """Every failed agent or network check, human-readable; empty if all pass."""
        out = [v for a in self.agents for v in a.violations()]
        if not self.assumption4:
            out.append(f"Assumption 4 fails: agents {list(self.unreachable)} are not reachable from the leader")
        for name, product in self.condition_2_15().items():
            if not product < 1.0:
                gamma = next(a.gamma for a in self.agents if a.name == name)
                out.append(
                    f"agent {name}: condition (2.15) fails, gamma_i rho(FA) = {gamma:.6g} x {self.rho_FA:.6g} "
                    f"= {product:.6g} >= 1"
                )
        if not self.coupled_hurwitz:
            lam = self.coupled_slowest_eigenvalue
            out.append(
                f"coupled reference models are not Hurwitz (eigenvalue {lam.real:.4g}{lam.imag:+.4g}j 1/s, Remark 1)"
            )
        return out

    def to_dict(self) -> dict:
        """JSON-safe dictionary of all results."""
        lam = self.coupled_slowest_eigenvalue
        return {
            "graph": self.graph,
            "agents": [a.to_dict() for a in self.agents],
            "rho_FA": self.rho_FA,
            "assumption4": self.assumption4,
            "unreachable": list(self.unreachable),
            "condition_2_15": {k: _json_float(v) for k, v in self.condition_2_15().items()},
            "coupled_slowest_eigenvalue": [float(lam.real), float(lam.imag)],
            "coupled_hurwitz": self.coupled_hurwitz,
            "violations": self.violations(),
        }


@dataclass(frozen=True)
class AgentDesign:
    """Inputs of one agent's design: model (A, B, C) and nominal gains (K1, K2)."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    K1: np.ndarray
    K2: np.ndarray


def check_network(
    graph: CommunicationGraph, designs: Mapping[str, AgentDesign], Q: Mapping[str, np.ndarray] | None = None
) -> NetworkDesignReport:
    """Check every agent (see :func:`check_agent`) and the network (Assumption 4, eq. 2.15).

    Args:
        graph: the communication graph.
        designs: one AgentDesign per name in ``graph.names``.
        Q: optional Lyapunov weights per agent name (default identity).
    """
    missing = [n for n in graph.names if n not in designs]
    if missing:
        raise ValueError(f"no design given for agents {missing}")
    Q = Q or {}
    agents = tuple(
        check_agent(n, d.A, d.B, d.C, d.K1, d.K2, Q.get(n)) for n, d in ((n, designs[n]) for n in graph.names)
    )
    models = {n: reference_model_matrices(d.A, d.B, d.C, d.K1, d.K2) for n, d in designs.items() if n in graph.names}
    lam = np.linalg.eigvals(coupled_reference_matrix(graph, models))
    slowest = complex(lam[np.argmax(lam.real)])
    return NetworkDesignReport(
        graph=graph.to_dict(),
        agents=agents,
        rho_FA=graph.rho_FA(),
        assumption4=graph.satisfies_assumption4,
        unreachable=graph.unreachable_from_leader(),
        coupled_slowest_eigenvalue=slowest,
    )
