"""Closed forms of thesis Sec. 3.3-3.5 and their extensions.

Thesis results (one driver b, one misbehaving agent d, constant c = c_bar, w = w_bar):

* Sec. 3.3, (3.3)-(3.6): with no control input the average (1/n) 1^T x(t) = (1/n) 1^T x(0) +
  (1/n) int_0^t w grows without bound when int w diverges (:func:`uncontrolled_average`).
* Lemma 1: A_g of (3.12) is Hurwitz (:func:`lemma1`).
* Lemma 2: b^T J^-1 = gamma1^-1 1^T (:func:`lemma2_residual`).
* Theorem 1, (3.16): x* = 1 c + J^-1 (d - b) w; z* = w / gamma2 (:func:`theorem1`).
* Corollary 1, (3.26)-(3.27): e~(t) = x(t) - J^-1 [gamma1 b, d - b] u*(t) = C_g zeta(t), with
  zeta' = A_g zeta + A_g^-1 B_g u*'(t); bound in :func:`corollary1`.
* Theorem 2, (3.31)-(3.32), trees: x*_i = c + d_G(v_d, v_k) w for v_i in V_k
  (:func:`path_partition`, :func:`theorem2`).
* Corollary 3, (3.33)-(3.34): max |x*_i - c| = d_G(v_d, v_m) |w| on V_m, min 0 on V_d
  (:func:`corollary3`).

Extensions (beyond the thesis; proofs in docs/network.md):

* x* - 1 c = w phi with L phi = d - b, phi_d = 0: the electrical potential of a unit current
  from v_m to v_d, so max |x*_i - c| = |w| R_eff(v_d, v_m) on any connected graph, independent
  of gamma1, gamma2 (:func:`effective_resistance`, :func:`potential_argmax`).
* several drivers B (n, p) and misbehaving agents D (n, q), J = L + gamma1 B B^T:
  x* = 1 c + J^-1 (I - B (B^T J^-1 B)^-1 B^T J^-1) D w  (:func:`theorem1`), equal to the
  grounded-Laplacian form x*_F = c + L_FF^-1 (D w)_F, x*_drivers = c (:func:`steady_state_grounded`).
* Theorem 2 on graphs with cycles: it holds (with V_k the components left when the edges of
  P_dm are deleted) exactly when P_dm is the unique d-m path (:func:`path_partition`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
import scipy.linalg

from mjbench.network.graphs import Graph
from mjbench.network.model import NetworkSystem


# -- Sec. 3.3: no control input -----------------------------------------------------------


def uncontrolled_average(x0: np.ndarray, t: np.ndarray, w_integral: np.ndarray) -> np.ndarray:
    """(1/n) 1^T x(t) for (3.3): mean(x0) + int_0^t w / n, from (3.6); ``w_integral`` = int_0^t w."""
    return float(np.mean(x0)) + np.asarray(w_integral) / len(x0)


# -- Lemmas 1, 2 --------------------------------------------------------------------------


@dataclass(frozen=True)
class Stability:
    """Eigenvalues of A_g: ``hurwitz`` iff max real part < 0; ``slowest`` = that max (1/s)."""

    eigenvalues: np.ndarray
    slowest: float
    hurwitz: bool

    def settling_time(self, factor: float = 1e-9) -> float:
        """Time (s) for e^{slowest t} to fall to ``factor`` (inf if not Hurwitz)."""
        return float(np.log(1.0 / factor) / -self.slowest) if self.hurwitz else float("inf")


def lemma1(system: NetworkSystem) -> Stability:
    """Lemma 1: A_g Hurwitz (numerically: the largest real part of eig(A_g) is < 0)."""
    eig = np.linalg.eigvals(system.A_g)
    slowest = float(np.max(eig.real)) if eig.size else 0.0
    scale = max(1.0, float(np.max(np.abs(eig)))) if eig.size else 1.0
    return Stability(eig, slowest, slowest < -1e-12 * scale)


def lemma2_residual(system: NetworkSystem) -> float:
    """max | J^-1 B 1_p - 1_n / gamma1 | (Lemma 2 for p = 1: b^T J^-1 = 1^T / gamma1, J symmetric)."""
    r = np.linalg.solve(system.J, system.B.sum(axis=1))
    return float(np.max(np.abs(r - 1.0 / system.gamma1)))


# -- Theorem 1 and its multi-agent extension -----------------------------------------------


def theorem1(system: NetworkSystem, c: float, w: float | Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """(x*, z*) for constant c, w. Shapes (n,), (p,).

    p = 1: x* = 1 c + J^-1 (D w - b 1^T w) (for q = 1 exactly (3.16)), z* = (1^T w) / gamma2 (3.22).
    p > 1: x* = 1 c + J^-1 (D w - B gamma2 z*), gamma2 z* = (B^T J^-1 B)^-1 B^T J^-1 D w.
    """
    if system.p == 0:
        raise ValueError("no driver: the uncontrolled network (3.3) has no steady state")
    w = np.broadcast_to(np.asarray(w, dtype=float), (system.q,))
    n = system.n
    dw = system.D @ w
    if system.p == 1:
        x = np.full(n, float(c)) + np.linalg.solve(system.J, dw - system.b * w.sum())
        return x, np.array([w.sum() / system.gamma2])
    jinv_b = np.linalg.solve(system.J, system.B)
    jinv_dw = np.linalg.solve(system.J, dw)
    g2z = np.linalg.solve(system.B.T @ jinv_b, system.B.T @ jinv_dw)
    x = np.full(n, float(c)) + jinv_dw - jinv_b @ g2z
    return x, g2z / system.gamma2


def steady_state_eq320(system: NetworkSystem, u_bar: Sequence[float]) -> np.ndarray:
    """eta* = -A_g^-1 B_g u_bar (3.20), (n+p,), for u_bar = [c, w_1..w_q]."""
    return -np.linalg.solve(system.A_g, system.B_g @ np.asarray(u_bar, dtype=float))


def steady_state_grounded(graph: Graph, drivers: Sequence[int], misbehaving: Sequence[int], c: float,
                          w: float | Sequence[float]) -> np.ndarray:
    """x* from the grounded Laplacian: x*_drivers = c, L_FF (x*_F - c) = (D w)_F on the other nodes F.

    Independent of gamma1, gamma2 (indices, not labels). Shape (n,).
    """
    n = graph.n
    w = np.broadcast_to(np.asarray(w, dtype=float), (len(misbehaving),))
    dw = np.zeros(n)
    np.add.at(dw, list(misbehaving), w)
    free = np.setdiff1d(np.arange(n), list(drivers))
    x = np.full(n, float(c))
    if free.size:
        lap = graph.laplacian
        x[free] += np.linalg.solve(lap[np.ix_(free, free)], dw[free])
    return x


# -- effective resistance, the potential picture --------------------------------------------


def effective_resistance(graph: Graph, a: int, b: int) -> float:
    """R_eff(a, b) with unit conductance on every edge (indices); 0 when a == b."""
    if a == b:
        return 0.0
    keep = np.setdiff1d(np.arange(graph.n), [b])
    rhs = (keep == a).astype(float)
    phi = np.linalg.solve(graph.laplacian[np.ix_(keep, keep)], rhs)
    return float(phi[np.searchsorted(keep, a)])


def resistance_matrix(graph: Graph) -> np.ndarray:
    """All-pairs R_eff, (n, n), from the Laplacian pseudo-inverse."""
    lp = np.linalg.pinv(graph.laplacian, hermitian=True)
    diag = np.diag(lp)
    r = diag[:, None] + diag[None, :] - 2 * lp
    np.fill_diagonal(r, 0.0)
    return np.maximum(r, 0.0)


def potential_argmax(graph: Graph, d: int, m: int) -> list[int]:
    """Indices where |x*_i - c| is largest (w != 0, d != m): v_m and the components of
    G - {v_d, v_m} attached to v_m only (on a tree: V_m of (3.31))."""
    out = [m]
    for comp in graph.components_without_nodes([d, m]):
        touches = {v for u in comp for v in graph.neighbours[u] if v in (d, m)}
        if touches == {m}:
            out.extend(comp)
    return sorted(out)


def deviation_extremes(x_star: np.ndarray, c: float) -> tuple[float, list[int], list[int]]:
    """(max_i |x*_i - c|, argmax indices, argmin indices), ties within 1e-9 (relative to max(1, max))."""
    dev = np.abs(np.asarray(x_star) - c)
    top = float(dev.max())
    tol = 1e-9 * max(1.0, top)
    return top, [int(i) for i in np.flatnonzero(dev >= top - tol)], [int(i) for i in np.flatnonzero(dev <= dev.min() + tol)]


# -- Theorem 2 (trees) and the unique-path extension ---------------------------------------


@dataclass(frozen=True)
class PathPartition:
    """P_dm and the partition {V_k} of (3.31).

    ``path``: indices v_d = path[0], ..., v_m = path[-1]; ``part[i]`` = k such that v_i is in
    V_{path[k]}, which equals d_G(v_d, v_k).
    """

    path: list[int]
    part: np.ndarray

    def members(self, k: int) -> list[int]:
        """V_{path[k]} as indices."""
        return [int(i) for i in np.flatnonzero(self.part == k)]


def path_partition(graph: Graph, d: int, m: int) -> PathPartition:
    """The partition (3.31) of V(G) by the vertex of P_dm where each node's paths join it.

    Defined when the d-m path is unique (every tree; a graph with cycles when every edge of
    P_dm is a bridge): V_k is the component of v_k once the edges of P_dm are deleted.

    Raises:
        ValueError: the d-m path is not unique.
    """
    if not graph.has_unique_path(d, m):
        raise ValueError("the driver-misbehaver path is not unique; (3.31) does not define a partition")
    path = graph.shortest_path(d, m)
    comp = graph.components_without_edges(list(zip(path, path[1:])))
    where = {int(comp[v]): k for k, v in enumerate(path)}
    return PathPartition(path, np.array([where[int(comp[i])] for i in range(graph.n)]))


def theorem2(graph: Graph, d: int, misbehaving: Sequence[int] | int, c: float, w: float | Sequence[float],
             require_tree: bool = True) -> np.ndarray:
    """x*_i = c + d_G(v_d, v_k) w for v_i in V_k (3.32); shape (n,). Indices, not labels.

    Several misbehaving agents (one driver): the sum of (3.32) over them (superposition of (3.16)).
    ``require_tree=False`` applies the same formula on any graph whose d-m paths are unique.
    """
    if require_tree and not graph.is_tree:
        raise ValueError("Theorem 2 needs a tree")
    ms = [misbehaving] if isinstance(misbehaving, (int, np.integer)) else list(misbehaving)
    ws = np.broadcast_to(np.asarray(w, dtype=float), (len(ms),))
    x = np.full(graph.n, float(c))
    for m, wm in zip(ms, ws):
        x += path_partition(graph, d, m).part * wm
    return x


@dataclass(frozen=True)
class Corollary3:
    """(3.33)-(3.34) for a tree: max deviation d_G(v_d, v_m)|w| on V_m; min 0 on V_d (indices)."""

    max_deviation: float
    argmax: list[int]
    argmin: list[int]


def corollary3(graph: Graph, d: int, m: int, w: float) -> Corollary3:
    """Corollary 3 from the partition (tree, or unique d-m path); argmax/argmin are index lists.

    With w = 0 or d = m every deviation is 0 and every node is both argmax and argmin.
    """
    part = path_partition(graph, d, m)
    top = (len(part.path) - 1) * abs(w)
    if top == 0.0:
        everyone = list(range(graph.n))
        return Corollary3(0.0, everyone, everyone)
    return Corollary3(top, part.members(len(part.path) - 1), part.members(0))


# -- Corollary 1: time-varying inputs -------------------------------------------------------


@dataclass(frozen=True)
class Corollary1:
    """Corollary 1 and a bound on e~(t) = x(t) - x_ref(t), x_ref(t) = -C_g A_g^-1 B_g u*(t).

    For p = 1, x_ref(t) = J^-1 [gamma1 b, d - b] u*(t) (3.29). Bound, per node i (all (n,)):

        |e~_i(t)| <= |C_g e^{A_g t} zeta(0)|_i + sum_{jumps t_k <= t} |C_g e^{A_g (t - t_k)} K du_k|_i
                     + sum_j G_ij sup|u*_j'|,        K = A_g^-1 B_g, G = int_0^inf |C_g e^{A_g s} K| ds.

    Attributes:
        gain: G, (n, 1+q), entrywise L1 norms of the impulse response (trapezoid quadrature).
        derivative_bound: sup |u*_j'| per input, (1+q,).
        ultimate: sum_j G_ij sup|u*_j'|, (n,): limsup of |e~_i| once the jumps have decayed.
        t, e_tilde, bound: (N,), (N, n), (N, n) on the trajectory's samples.
    """

    gain: np.ndarray
    derivative_bound: np.ndarray
    ultimate: np.ndarray
    t: np.ndarray
    e_tilde: np.ndarray
    bound: np.ndarray


def impulse_l1_gain(a: np.ndarray, k: np.ndarray, n_out: int, slowest: float, max_steps: int = 400_000) -> np.ndarray:
    """int_0^T |[e^{A s} K]_{ij}| ds for the first ``n_out`` rows, T = 40 / |slowest| (e^-40 tail).

    Trapezoid rule on a uniform grid of step h = min(0.05 / rho(A), T / max_steps); kinks at sign
    changes cost O(h^2) locally. Shape (n_out, k.shape[1]).
    """
    rho = max(float(np.max(np.abs(np.linalg.eigvals(a)))), 1e-12)
    horizon = 40.0 / abs(slowest)
    h = min(0.05 / rho, horizon / 1000.0)
    steps = int(np.ceil(horizon / h))
    if steps > max_steps:
        steps = max_steps
        h = horizon / steps
    step = scipy.linalg.expm(a * h)
    current = k.copy()
    total = 0.5 * np.abs(current[:n_out])
    for _ in range(steps):
        current = step @ current
        total += np.abs(current[:n_out])
    total -= 0.5 * np.abs(current[:n_out])
    return total * h


def corollary1(system: NetworkSystem, trajectory, eta0: np.ndarray) -> Corollary1:
    """Evaluate Corollary 1 on a simulated trajectory (p >= 1). See :class:`Corollary1`."""
    if system.p == 0:
        raise ValueError("Corollary 1 needs a driver (A_g Hurwitz)")
    n = system.n
    a, bg = system.A_g, system.B_g
    k_mat = np.linalg.solve(a, bg)
    stab = lemma1(system)
    gain = impulse_l1_gain(a, k_mat, n, stab.slowest)
    dbound = np.array([s.derivative_bound() for s in system.signals])
    ultimate = gain @ dbound
    t = trajectory.t
    u = system.inputs(t)  # (N, 1+q)
    x_ref = -(u @ k_mat.T)[:, :n]
    e_tilde = trajectory.x - x_ref
    # homogeneous part and jump responses: propagate with e^{A_g dt} on the sample grid
    zeta0 = np.asarray(eta0, dtype=float) + k_mat @ system.inputs(0.0)
    jumps = []
    for j, sig in enumerate(system.signals):
        for tk, delta in sig.jumps(float(t[-1]) + 1e-12):
            du = np.zeros(1 + system.q)
            du[j] = delta
            jumps.append((tk, k_mat @ du))
    bound = np.empty_like(e_tilde)
    free = _propagate(a, zeta0, t, 0.0)
    bound[:] = np.abs(free[:, :n])
    for tk, vec in jumps:
        resp = _propagate(a, vec, t, tk)
        bound += np.abs(resp[:, :n])
    bound += ultimate[None, :]
    return Corollary1(gain, dbound, ultimate, t, e_tilde, bound)


def _propagate(a: np.ndarray, v0: np.ndarray, t: np.ndarray, t0: float) -> np.ndarray:
    """e^{A (t - t0)} v0 for t >= t0 (zero before), on the sample grid t."""
    out = np.zeros((len(t), len(v0)))
    idx = np.flatnonzero(t >= t0)
    if idx.size == 0:
        return out
    v = scipy.linalg.expm(a * (t[idx[0]] - t0)) @ v0
    out[idx[0]] = v
    if idx.size > 1:
        h = t[1] - t[0]
        step = scipy.linalg.expm(a * h)
        for i in idx[1:]:
            v = step @ v
            out[i] = v
    return out


# -- periodic steady state for constant + sinusoidal inputs ----------------------------------


def periodic_steady_state(system: NetworkSystem, t: np.ndarray, t_from: float) -> np.ndarray | None:
    """x_ss(t), (N, n), for inputs that after ``t_from`` are constants plus sinusoids.

    x_ss(t) = C_g [-A_g^-1 B_g u0 + sum_omega Im((j omega I - A_g)^-1 B_g U_omega e^{j omega t})],
    where u*_j(t) = u0_j + sum_omega Im(U_omega,j e^{j omega t}). None when some input has a ramp
    after ``t_from`` (unbounded) or when A_g is not Hurwitz.
    """
    if system.p == 0 or not lemma1(system).hurwitz:
        return None
    forms = [s.segment_form(t_from, t_from + 1.0) for s in system.signals]
    if any(f.a1 != 0.0 for f in forms):
        return None
    n = system.n
    a, bg = system.A_g, system.B_g
    u0 = np.array([f.a0 for f in forms])
    x = np.tile(-np.linalg.solve(a, bg @ u0)[:n], (len(t), 1))
    for omega in sorted({w for f in forms for w in f.trig}):
        big_u = np.array([complex(*f.trig.get(omega, (0.0, 0.0))) for f in forms])
        resp = np.linalg.solve(1j * omega * np.eye(a.shape[0]) - a, bg @ big_u)[:n]
        x += np.imag(resp[None, :] * np.exp(1j * omega * np.asarray(t))[:, None])
    return x
