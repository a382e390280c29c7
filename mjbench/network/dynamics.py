"""Simulate the closed loop (3.12) (or the uncontrolled network (3.3)).

Two integrators, selected by the scenario's ``integrator.method``:

``exact``
    The inputs c(t), w(t) are, between breakpoints, outputs of a linear exosystem
    s' = S s (states 1, t - t_a, sin(omega t), cos(omega t)); the closed loop augmented with it,
    xi = [eta; s], xi' = [[A_g, B_g C_s], [0, S]] xi, is propagated with the matrix
    exponential (scipy.linalg.expm). Error: round-off only (relative ~1e-13 for the runs
    shipped; each output step multiplies by one expm).
``adaptive``
    scipy.integrate.solve_ivp (DOP853, rtol, atol from the scenario; defaults 1e-10, 1e-12) on
    the literal right-hand side :meth:`NetworkSystem.rhs_literal`, restarted at every breakpoint
    so that no step straddles a jump.

Both return the states at ``samples`` equally spaced times on [0, duration].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.integrate
import scipy.linalg

from mjbench.network.model import NetworkSystem


@dataclass(frozen=True)
class Trajectory:
    """Sampled solution. ``t`` (N,) s; ``x`` (N, n) agent states; ``z`` (N, p) driver integrators."""

    t: np.ndarray
    x: np.ndarray
    z: np.ndarray
    method: str
    tolerance: str

    @property
    def eta(self) -> np.ndarray:
        """(N, n + p) = [x, z]."""
        return np.concatenate([self.x, self.z], axis=1)


def breakpoints(system: NetworkSystem, t_end: float) -> list[float]:
    """Times in (0, t_end) where some input jumps or kinks."""
    return sorted({p for s in system.signals for p in s.breakpoints(t_end)})


def simulate(system: NetworkSystem, eta0: np.ndarray, duration: float, samples: int = 2001,
             method: str = "exact", rtol: float = 1e-10, atol: float = 1e-12) -> Trajectory:
    """Integrate (3.12) from eta(0) = ``eta0`` ((n+p,)) over [0, ``duration``] s."""
    eta0 = np.asarray(eta0, dtype=float)
    if eta0.shape != (system.n + system.p,):
        raise ValueError(f"eta0 must have shape ({system.n + system.p},), got {eta0.shape}")
    grid = np.linspace(0.0, duration, samples)
    edges = [0.0, *breakpoints(system, duration), duration]
    if method == "exact":
        out = _exact(system, eta0, grid, edges)
        tol = "exact (matrix exponential of the closed loop augmented with the input exosystem; round-off only)"
    elif method == "adaptive":
        out = _adaptive(system, eta0, grid, edges, rtol, atol)
        tol = f"solve_ivp DOP853 rtol={rtol:g} atol={atol:g}, restarted at {len(edges) - 2} breakpoints"
    else:
        raise ValueError(f"unknown integrator {method!r}")
    n = system.n
    return Trajectory(grid, out[:, :n], out[:, n:], method, tol)


def _exosystem(system: NetworkSystem, t_a: float, t_b: float):
    """(S, C_s, s(t_a)) for the segment [t_a, t_b): u*(t) = C_s s(t), s' = S s."""
    forms = [sig.segment_form(t_a, t_b) for sig in system.signals]
    omegas = sorted({w for f in forms for w in f.trig})
    ns = 2 + 2 * len(omegas)
    s_mat = np.zeros((ns, ns))
    s_mat[1, 0] = 1.0  # d/dt (t - t_a) = 1
    s0 = np.zeros(ns)
    s0[0] = 1.0
    c_mat = np.zeros((len(forms), ns))
    for k, omega in enumerate(omegas):
        i = 2 + 2 * k
        s_mat[i, i + 1] = omega  # d/dt sin = omega cos
        s_mat[i + 1, i] = -omega  # d/dt cos = -omega sin
        s0[i], s0[i + 1] = np.sin(omega * t_a), np.cos(omega * t_a)
    for j, f in enumerate(forms):
        c_mat[j, 0] = f.a0
        c_mat[j, 1] = f.a1
        for k, omega in enumerate(omegas):
            alpha, beta = f.trig.get(omega, (0.0, 0.0))
            c_mat[j, 2 + 2 * k] = alpha
            c_mat[j, 3 + 2 * k] = beta
    return s_mat, c_mat, s0


def _exact(system: NetworkSystem, eta0: np.ndarray, grid: np.ndarray, edges: list[float]) -> np.ndarray:
    a_g, b_g = system.A_g, system.B_g
    m = a_g.shape[0]
    out = np.empty((len(grid), m))
    out[0] = eta0
    eta = eta0.copy()
    h = grid[1] - grid[0] if len(grid) > 1 else 0.0
    k = 1  # next grid index to fill
    for t_a, t_b in zip(edges, edges[1:]):
        if t_b <= t_a:
            continue
        s_mat, c_mat, s0 = _exosystem(system, t_a, t_b)
        ns = len(s0)
        big = np.zeros((m + ns, m + ns))
        big[:m, :m] = a_g
        big[:m, m:] = b_g @ c_mat
        big[m:, m:] = s_mat
        xi = np.concatenate([eta, s0])
        t_now = t_a
        e_h = None  # expm(big h), built on first use
        while k < len(grid) and grid[k] <= t_b:
            delta = grid[k] - t_now
            if abs(delta - h) <= 1e-12 * h:
                if e_h is None:
                    e_h = scipy.linalg.expm(big * h)
                xi = e_h @ xi
            else:
                xi = scipy.linalg.expm(big * delta) @ xi
            out[k] = xi[:m]
            t_now = grid[k]
            k += 1
        if t_b > t_now:
            xi = scipy.linalg.expm(big * (t_b - t_now)) @ xi
        eta = xi[:m]
    return out


def _adaptive(system: NetworkSystem, eta0: np.ndarray, grid: np.ndarray, edges: list[float],
              rtol: float, atol: float) -> np.ndarray:
    n = system.n

    segment = [0.0, 0.0]
    # DOP853's dense output (used for t_eval) is less accurate than its steps: cap the step at
    # the sample spacing so that the interpolation error stays below the tolerances
    max_step = float(grid[1] - grid[0]) if len(grid) > 1 else np.inf

    def rhs(t, eta):
        # the inputs are right-continuous: a stage at the segment's end must see the left limit
        t_in = min(max(t, segment[0]), np.nextafter(segment[1], segment[0]))
        xdot, zdot = system.rhs_literal(t_in, eta[:n].copy(), eta[n:])
        return np.concatenate([xdot, zdot])

    out = np.empty((len(grid), len(eta0)))
    out[0] = eta0
    eta = eta0.copy()
    k = 1
    for t_a, t_b in zip(edges, edges[1:]):
        if t_b <= t_a:
            continue
        segment[:] = [t_a, t_b]
        mid_sample = grid[(grid > t_a) & (grid <= t_b)]
        sol = scipy.integrate.solve_ivp(
            rhs, (t_a, t_b), eta, method="DOP853", rtol=rtol, atol=atol, max_step=max_step,
            t_eval=np.concatenate([mid_sample, [t_b]]) if (len(mid_sample) == 0 or mid_sample[-1] < t_b) else mid_sample,
        )
        if not sol.success:
            raise RuntimeError(f"solve_ivp failed on [{t_a:g}, {t_b:g}]: {sol.message}")
        count = len(mid_sample)
        out[k : k + count] = sol.y[:, :count].T
        k += count
        eta = sol.y[:, -1]
    return out
