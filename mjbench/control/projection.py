"""The projection operator of thesis eq. 2.1-2.2 (after Lavretsky and Gibson; refs. [24], [15]).

Convex function (theta in R^s, theta_max > 0, tolerance eps > 0)::

    f(theta)      = ((1 + eps) theta^T theta - theta_max^2) / (eps theta_max^2)
    grad f(theta) = 2 (1 + eps) theta / (eps theta_max^2)

Operator, for y in R^s and a symmetric positive-definite Gamma (s, s) (eq. 2.1)::

    Proj(theta, y) = (I - f(theta) Gamma grad f grad f^T / (grad f^T Gamma grad f)) y
                         if f(theta) > 0 and y^T grad f(theta) > 0,
                   = y   otherwise.

Column-wise matrix form (eq. 2.2): Proj_m(Theta, Y) = [Proj(col_j Theta, col_j Y)]_j.
In the weight update (2.20) the thesis passes y = Gamma_W sigma xi~^T P Bbar (already
multiplied by Gamma_W) and uses Gamma = Gamma_W inside the operator (Sec. 2.6).

Level sets: f = 0 on ||theta|| = theta_max / sqrt(1 + eps) (the bound of Assumption 1 on
the true weights) and f = 1 on ||theta|| = theta_max exactly, since
(1 + eps) r^2 - theta_max^2 = eps theta_max^2  <=>  r^2 = theta_max^2.

Properties (checked in tests/test_control_math.py):

* grad f^T Proj(theta, y) = (1 - f(theta)) grad f^T y when the correction is active, so
  along theta' = Proj(theta, y), f cannot grow past 1: in continuous time ||theta|| <= theta_max
  for all t if ||theta(0)|| <= theta_max. With forward Euler of step h the bound holds up to
  the step error: ||theta_k||^2 <= (theta_max + h V)^2 + k h^2 V^2, V = max_k ||Proj(theta_k, y_k)||
  (a step from inside moves at most h V; outside, the radial part of the step is inward and
  only the h^2 ||v||^2 term can add to ||theta||^2).
* Stiffness. In the layer 0 < f < 1 (thickness ~ eps theta_max / 2) the radial part of
  theta' = Proj(theta, y) obeys f' = -lambda (f - 1) with lambda = 2 (1 + eps) theta^T y /
  (eps theta_max^2), up to ~ 2 ||y|| / (eps theta_max). One Euler step of length h is therefore
  accurate and monotone for h ||y|| < ~ eps theta_max / 2, oscillates (||theta|| overshooting
  theta_max by up to ~ h ||y||) beyond ~ eps theta_max, and diverges for h ||y|| of about
  20 eps theta_max and more (checked numerically with eps = 0.01). The agent law sub-steps
  accordingly (:mod:`mjbench.control.agent_law`).
* (theta - theta*)^T Gamma^-1 (Proj(theta, y) - y) <= 0 for every theta* with f(theta*) <= 0,
  the inequality the Lyapunov proof of Theorem 3 in [15] relies on.
"""

from __future__ import annotations

import numpy as np

from mjbench.control.ordered import dot, matvec


def convex_bound_function(theta: np.ndarray, theta_max: float, eps: float) -> float:
    """f(theta) of eq. 2.1 (dimensionless); f <= 0 inside radius theta_max/sqrt(1+eps), f = 1 at theta_max."""
    theta = np.asarray(theta, dtype=float).reshape(-1)
    return float(((1.0 + eps) * dot(theta, theta) - theta_max**2) / (eps * theta_max**2))


def convex_bound_gradient(theta: np.ndarray, theta_max: float, eps: float) -> np.ndarray:
    """grad f(theta) = 2 (1 + eps) theta / (eps theta_max^2), shape (s,)."""
    theta = np.asarray(theta, dtype=float).reshape(-1)
    return 2.0 * (1.0 + eps) * theta / (eps * theta_max**2)


def _check_args(theta_max: float, eps: float) -> None:
    if not theta_max > 0.0:
        raise ValueError(f"theta_max must be > 0, got {theta_max}")
    if not eps > 0.0:
        raise ValueError(f"projection tolerance eps must be > 0, got {eps}")


def proj(theta: np.ndarray, y: np.ndarray, Gamma: np.ndarray, theta_max: float, eps: float) -> np.ndarray:
    """Proj(theta, y) of eq. 2.1.

    Args:
        theta: current estimate, shape (s,) (or (s, 1)).
        y: the unprojected rate, shape like theta (units of theta per second).
        Gamma: (s, s) symmetric positive definite (the thesis uses Gamma_W).
        theta_max: projection norm bound (same units as theta).
        eps: projection tolerance (dimensionless, > 0).

    Returns:
        The projected rate, shape (s,).
    """
    _check_args(theta_max, eps)
    theta = np.asarray(theta, dtype=float).reshape(-1)
    y = np.asarray(y, dtype=float).reshape(-1)
    f = convex_bound_function(theta, theta_max, eps)
    if f <= 0.0:
        return y.copy()
    g = convex_bound_gradient(theta, theta_max, eps)
    gy = dot(g, y)
    if gy <= 0.0:
        return y.copy()
    Gg = matvec(Gamma, g)
    return y - (f * gy / dot(g, Gg)) * Gg


def proj_m(Theta: np.ndarray, Y: np.ndarray, Gamma: np.ndarray, theta_max: float, eps: float) -> np.ndarray:
    """Proj_m(Theta, Y) of eq. 2.2: :func:`proj` on each column, theta_max bounding each column.

    Args:
        Theta: (s, m) current estimate (the thesis' W_hat, m = 1 input).
        Y: (s, m) unprojected rate.
        Gamma: (s, s) positive definite, shared by all columns.
        theta_max, eps: as in :func:`proj`.

    Returns:
        (s, m) projected rate.
    """
    Theta = np.asarray(Theta, dtype=float)
    Y = np.asarray(Y, dtype=float)
    if Theta.ndim != 2 or Theta.shape != Y.shape:
        raise ValueError(f"Theta and Y must be 2-D with equal shapes, got {Theta.shape} and {Y.shape}")
    out = np.empty_like(Y)
    for j in range(Theta.shape[1]):
        out[:, j] = proj(Theta[:, j], Y[:, j], Gamma, theta_max, eps)
    return out
