"""Fit a cart's unmodeled parameters to its log: multiple short shooting segments, least squares.

Per cart (carts on one track interact only through collisions, which an identification log
should not hold), the residual of a parameter vector p is, over every segment and compared
sample,

    r = [x_sim(t_k; p) - x_meas(t_k)] / q_x,   and for a pendulum cart also   [theta_sim - theta_meas] / q_theta

each channel in units of its encoder count (q_x = 22.7485 um, q_theta = 2 pi / 4096 rad:
the scenario's ``sensors``), so that each is weighed by the resolution it was measured with. x_sim comes from ``mujoco.rollout`` of the cart's single-cart plant from each
segment's estimated initial state with the logged voltage (:mod:`mjbench.calibrate.segments`).
The optimizer works on p / scale (scale = the initial value, or the parameter's typical size
when it starts at 0; a static friction fitted with its Coulomb friction as its excess over it,
:func:`static_as_excess`) and evaluates a whole finite-difference Jacobian in one batched
rollout (one model per perturbed column, every segment, threaded).

The least squares is MuJoCo's system-identification toolbox, ``mujoco.sysid.optimize`` with
its ``mujoco`` backend (``mujoco.minimize.least_squares``); without the ``mujoco[sysid]`` extra
the same problem goes to ``mujoco.minimize.least_squares`` directly. The 95 % intervals are
the cluster-robust sandwich over segments (:func:`_intervals`, docs/calibration.md).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import mujoco
import mujoco.rollout
import numpy as np

from mjbench.calibrate.parameters import FitKey, current_value, with_values
from mjbench.calibrate.segments import CartSegments, cut_segments
from mjbench.platform.builder import build_plant
from mjbench.scenario.parts import plant_parts

FD_STEP = 1e-3  # finite-difference step of the scaled variable (relative to the parameter's scale)
PRIOR_WEIGHT = 0.1  # a weak pull to the initial values (per unit of scaled variable): it settles the
# directions the log cannot see (the confounded sums of calibration.GROUPS) and costs the
# objective 0.01 for a 100 % change, against ~1e3-1e5 scaled residuals from the data
DEFAULT_SEGMENT_S = 0.2
DEFAULT_MAX_SEGMENTS = 60  # per cart: 12 s of the log; the recovery of docs/calibration.md was measured with it


def single_cart_scenario(scenario, name: str):
    """The scenario's plant with only cart ``name`` on the track (same place, same parameters)."""
    cart = next(c for c in scenario.platform.carts if c.name == name)
    platform = scenario.platform.model_copy(update={"carts": (cart,)})
    return scenario.model_copy(update={"platform": platform})


@dataclass
class CartProblem:
    """One cart's fit: its segments, its keys, the base scenario and the batched simulator."""

    scenario: object
    cart: str
    keys: list[FitKey]
    segments: CartSegments
    initial: np.ndarray  # (n,) the parameters' initial values (their units)
    scale: np.ndarray  # (n,) the scale of each optimizer variable
    transform: np.ndarray  # (n, n) T: parameters = T (scale * x)
    count_m: float  # the cart encoder's count (m): the position residuals' unit
    count_rad: float  # the pendulum encoder's count (rad)
    index: object  # the cart's CartIndex in the single-cart plant
    threads: int = field(default_factory=lambda: max(1, min(8, os.cpu_count() or 1)))
    evaluations: int = 0

    def __post_init__(self):
        self._datas = None

    @classmethod
    def build(cls, scenario, cart: str, keys: list[FitKey], log, length_s: float, max_segments: int | None = None):
        single = single_cart_scenario(scenario, cart)
        plant = build_plant(plant_parts(single))
        index = plant.carts[0]
        segments = cut_segments(log.time_s, log.carts[cart], index, scenario.physics.timestep_s, length_s,
                                plant.model.nq, plant.model.nv, max_segments)
        initial = np.array([current_value(scenario, k) for k in keys])
        transform = static_as_excess(keys)
        internal = np.linalg.solve(transform, initial)
        typical = np.array([k.quantity.typical for k in keys])
        scale = np.where(np.abs(internal) > 0, np.abs(internal), typical)
        sensors = scenario.sensors
        return cls(scenario, cart, keys, segments, initial, scale, transform, sensors.cart_encoder_m_per_count,
                   sensors.pendulum_encoder_rad_per_count, index)

    # --- parameters -> models -------------------------------------------------------------
    def to_physical(self, x: np.ndarray) -> np.ndarray:
        """The parameters (their units) of optimizer variables x, (n,) or (n, k)."""
        x = np.asarray(x, dtype=float)
        return self.transform @ (x * (self.scale if x.ndim == 1 else self.scale[:, None]))

    def to_x(self, physical: np.ndarray) -> np.ndarray:
        """The optimizer variables of parameters (their units), (n,) or (n, k)."""
        physical = np.asarray(physical, dtype=float)
        internal = np.linalg.solve(self.transform, physical)
        return internal / (self.scale if physical.ndim == 1 else self.scale[:, None])

    def values(self, x: np.ndarray) -> dict[FitKey, float]:
        return {k: float(v) for k, v in zip(self.keys, self.to_physical(x))}

    def scenario_at(self, x: np.ndarray):
        """The full scenario with the parameters ``x`` (scaled) set, validated."""
        values = self.values(x)
        values = _static_at_least_coulomb(self.scenario, values)
        return with_values(self.scenario, values)

    def model_at(self, x: np.ndarray) -> mujoco.MjModel:
        return build_plant(plant_parts(single_cart_scenario(self.scenario_at(x), self.cart))).model

    # --- simulation -------------------------------------------------------------------------
    def simulate(self, columns: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """Predicted positions (and angles) at the compared samples for each column of ``columns``
        (n_keys, k): arrays (k, S, K), each segment from its best initial state.

        Each segment is simulated from its estimated initial state; then that state's error is
        taken out by variable projection: the sensitivities G of the segment's predictions to
        its initial position, velocity (and angle, angular rate) come from one more rollout each
        (first column's model), and the prediction becomes x_sim + G d with d the least-squares
        correction. A velocity estimated from noisy counts is otherwise the largest error: 0.1
        mm/s over 0.2 s is 20 um, as large as the encoder count.
        """
        models = [self.model_at(columns[:, j]) for j in range(columns.shape[1])]
        seg, index = self.segments, self.index
        nseg, nstep, nmodel = seg.count, seg.nstep, len(models)
        nuisance = [("qpos", index.slide_qpos, 1e-5), ("qvel", index.slide_dof, 1e-4)]
        if index.has_pendulum:
            nuisance += [("qpos", index.hinge_qpos, 1e-4), ("qvel", index.hinge_dof, 1e-3)]
        starts = [(m, None) for m in models] + [(models[0], item) for item in nuisance]
        spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
        nstate = mujoco.mj_stateSize(models[0], spec)
        data = mujoco.MjData(models[0])
        initial = np.empty((len(starts), nseg, nstate))
        for b, (each, perturb) in enumerate(starts):
            qpos0, qvel0 = seg.qpos0.copy(), seg.qvel0.copy()
            if perturb is not None:
                field_name, address, delta = perturb
                (qpos0 if field_name == "qpos" else qvel0)[:, address] += delta
            bristle = lugre_steady_state(each, index, qvel0[:, index.slide_dof])
            for s in range(nseg):
                mujoco.mj_resetData(each, data)
                data.qpos[:] = qpos0[s]
                data.qvel[:] = qvel0[s]
                if bristle is not None:
                    data.act[index.friction_act] = bristle[s]
                data.time = seg.start_s[s]
                mujoco.mj_getState(each, data, initial[b, s], spec)
        if self._datas is None:
            self._datas = [mujoco.MjData(models[0]) for _ in range(self.threads)]
        batch_models = [each for each, _ in starts for _ in range(nseg)]
        control = np.tile(seg.control_v[:, :, None], (len(starts), 1, 1))
        out, _ = mujoco.rollout.rollout(batch_models, self._datas, initial.reshape(-1, nstate), control)
        self.evaluations += nmodel
        out = out.reshape(len(starts), nseg, nstep, nstate)
        mask = seg.mask()
        steps = np.where(mask, seg.sample_step, 0)
        rows = np.arange(nseg)[:, None]
        qpos_at = 1  # mjSTATE_FULLPHYSICS: time, then qpos
        channels = [(index.slide_qpos, self.count_m, seg.position_m)]
        if index.has_pendulum:
            channels.append((index.hinge_qpos, self.count_rad, seg.angle_rad))
        # observations in encoder counts, (batch, S, n_obs); padded samples are zero
        predicted = np.concatenate([out[:, rows, steps, qpos_at + address] / count for address, count, _ in channels], axis=2)
        measured = np.concatenate([np.nan_to_num(values) / count for _, count, values in channels], axis=1)
        valid = np.concatenate([mask] * len(channels), axis=1)
        predicted = np.where(valid[None], predicted, 0.0)
        measured = np.where(valid, measured, 0.0)
        deltas = np.array([delta for _, _, delta in nuisance])
        G = np.moveaxis((predicted[nmodel:] - predicted[0]) / deltas[:, None, None], 0, 2)  # (S, n_obs, D)
        residual = predicted[:nmodel] - measured[None]  # (k, S, n_obs)
        correction = -np.einsum("sdo,kso->ksd", np.linalg.pinv(G, rcond=1e-6), residual)
        best = predicted[:nmodel] + np.einsum("sod,ksd->kso", G, correction)
        width = mask.shape[1]
        position = best[:, :, :width] * self.count_m
        angle = best[:, :, width:] * self.count_rad if index.has_pendulum else None
        return position, angle

    def residual(self, x: np.ndarray) -> np.ndarray:
        """Scaled residuals (m_res + n,) for x (n,), or (m_res + n, k) for x (n, k): the data's and
        the prior's (``PRIOR_WEIGHT`` (x - x_initial))."""
        x = np.asarray(x, dtype=float)
        columns = x.reshape(x.shape[0], -1)
        position, angle = self.simulate(columns)
        prior = PRIOR_WEIGHT * (columns - self.to_x(self.initial)[:, None])
        r = np.concatenate([self.residual_from(position, angle), prior], axis=0)
        return r[:, 0] if x.ndim == 1 else r

    def residual_from(self, position: np.ndarray, angle: np.ndarray | None) -> np.ndarray:
        seg = self.segments
        mask = seg.mask()
        parts = [((position - seg.position_m[None]) / self.count_m)[:, mask]]
        if angle is not None:
            parts.append(((angle - seg.angle_rad[None]) / self.count_rad)[:, mask])
        return np.concatenate(parts, axis=1).T  # (m_res, k)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Box bounds of the optimizer variables (a static friction's excess over Coulomb: >= 0)."""
        lower = np.array([k.quantity.lower for k in self.keys]) / self.scale
        upper = np.array([k.quantity.upper for k in self.keys]) / self.scale
        return lower, upper


def static_as_excess(keys: list[FitKey]) -> np.ndarray:
    """T of ``parameters = T internal``: where a cart's Coulomb and static friction are both
    fitted, the optimizer's variable for the static one is its excess F_s - F_c >= 0.

    Fitting F_s directly needs a clamp F_s >= F_c, and a trial point beyond it sees a flat
    residual in F_s (and in the Stribeck speed, which then acts on nothing): measured, a fit
    from F_s 1.4 to a plant with 1.1 fell into that corner (F_s = F_c, v_s 0.0028 instead of
    0.02, poor-fit warning); with the excess as the variable it did not.
    """
    transform = np.eye(len(keys))
    index = {(k.cart, k.quantity.suffix): i for i, k in enumerate(keys)}
    for (cart, suffix), i in index.items():
        j = index.get((cart, "friction.coulomb_n"))
        if suffix == "friction.static_n" and j is not None:
            transform[i, j] = 1.0
    return transform


def lugre_steady_state(model: mujoco.MjModel, index, velocity_m_s: np.ndarray) -> np.ndarray | None:
    """The LuGre bristle state (``data.act``, motor side) of steady sliding at each cart
    velocity: z = g(w) / sigma_0 with g(w) = F_c + (F_s - F_c) exp(-(w / w_s)^2), w = gear v,
    times tanh(v / 1 mm/s) so that a cart at rest starts unloaded. None without friction.

    A segment that starts with z = 0 on a sliding cart gets a one-step bristle impulse (the
    damping sigma_1 dz/dt of the jump to the steady state) that moves it millimetres in 0.1 s;
    the steady state is exact for a sliding cart (docs/calibration.md). Reads dcmotor's LuGre
    parameters from the compiled model: ``actuator_biasprm[3:6]`` = (F_c, F_s, w_s) and
    ``actuator_dynprm[5]`` = sigma_0 (MuJoCo 4's layout; tests/test_calibrate.py checks it
    against a simulated slide).
    """
    actuator = index.actuator
    if index.friction_act is None or model.actuator_actnum[actuator] == 0:
        return None
    coulomb, static, stribeck = model.actuator_biasprm[actuator, 3:6]
    stiffness = model.actuator_dynprm[actuator, 5]
    gear = model.actuator_gear[actuator, 0]
    w = gear * np.asarray(velocity_m_s, dtype=float)
    g = coulomb + (static - coulomb) * np.exp(-np.square(w / stribeck)) if stribeck > 0 else np.full_like(w, coulomb)
    return np.tanh(np.asarray(velocity_m_s) / 1e-3) * g / stiffness


def _static_at_least_coulomb(scenario, values: dict[FitKey, float]) -> dict[FitKey, float]:
    """Keep static >= Coulomb friction (the schema's rule) by lifting static to Coulomb where a
    trial point crosses it: the optimizer then sees a flat residual there, not an error."""
    out = dict(values)
    by_suffix = {(k.cart, k.quantity.suffix): k for k in values}
    for (cart, suffix), key in by_suffix.items():
        if suffix != "friction.static_n":
            continue
        coulomb_key = by_suffix.get((cart, "friction.coulomb_n"))
        coulomb = values[coulomb_key] if coulomb_key else current_value(scenario, FitKey(cart, _quantity("friction.coulomb_n")))
        out[key] = max(values[key], coulomb)
    for (cart, suffix), key in by_suffix.items():
        if suffix == "friction.coulomb_n" and (cart, "friction.static_n") not in by_suffix:
            static = current_value(scenario, FitKey(cart, _quantity("friction.static_n")))
            out[key] = min(values[key], static)
    return out


def _quantity(suffix: str):
    from mjbench.calibrate.parameters import QUANTITIES

    return next(q for q in QUANTITIES if q.suffix == suffix)


@dataclass(frozen=True)
class CartFit:
    """The result of one cart's fit (values in the parameters' units)."""

    cart: str
    keys: list[FitKey]
    initial: np.ndarray
    value: np.ndarray
    ci95: np.ndarray  # (n, 2)
    residual_rms_before_m: float
    residual_rms_after_m: float
    residual_rms_before_rad: float | None  # the angle's, for a pendulum cart
    residual_rms_after_rad: float | None
    noise_position_m: float
    segments: int
    evaluations: int
    correlation: np.ndarray  # (n, n) of the estimates
    covariance: np.ndarray  # (n, n) of the estimates, in the parameters' units (pseudo-inverse: a
    # direction the log cannot see has no variance here; sums along the others are finite)
    position_before: np.ndarray = field(repr=False)  # (S, K) predicted positions, initial parameters
    position_after: np.ndarray = field(repr=False)
    problem: CartProblem = field(repr=False)
    angle_before: np.ndarray | None = field(default=None, repr=False)  # (S, K) predicted angles, a pendulum cart
    angle_after: np.ndarray | None = field(default=None, repr=False)


def fit_cart(problem: CartProblem, *, max_iterations: int = 30) -> CartFit:
    """Least squares over the cart's segments (module docstring); returns values and intervals."""
    lower, upper = problem.bounds()
    x0 = np.clip(problem.to_x(problem.initial), lower + 1e-6 * (upper - lower), upper - 1e-6 * (upper - lower))
    p0, a0 = problem.simulate(x0[:, None])
    x = _least_squares(problem, x0, (lower, upper), max_iterations)
    x = _restart_off_bounds(problem, x, x0, (lower, upper), max_iterations)
    r1, jac, p1, a1 = _jacobian(problem, x, (lower, upper))
    half_x, covariance_x = _intervals(r1, jac, problem.segments)
    to_physical = problem.transform * problem.scale[None, :]  # parameters = M x
    covariance = to_physical @ covariance_x @ to_physical.T
    blind = (np.abs(to_physical) > 0) & ~np.isfinite(half_x)[None, :]
    half = np.where(blind.any(axis=1), np.inf, 1.959964 * np.sqrt(np.clip(np.diag(covariance), 0.0, None)))
    d = np.sqrt(np.clip(np.diag(covariance), 1e-300, None))
    correlation = covariance / np.outer(d, d)
    values = _static_at_least_coulomb(problem.scenario, problem.values(x))
    value = np.array([values[k] for k in problem.keys])
    lo = np.array([k.quantity.lower for k in problem.keys])
    hi = np.array([k.quantity.upper for k in problem.keys])
    ci = np.column_stack([np.maximum(value - half, lo), np.minimum(value + half, hi)])
    return CartFit(
        cart=problem.cart, keys=problem.keys, initial=problem.initial, value=value, ci95=ci,
        residual_rms_before_m=_rms(p0[0], problem.segments.position_m, problem.segments.mask()),
        residual_rms_after_m=_rms(p1[0], problem.segments.position_m, problem.segments.mask()),
        residual_rms_before_rad=_rms(a0[0], problem.segments.angle_rad, problem.segments.mask()) if a0 is not None else None,
        residual_rms_after_rad=_rms(a1[0], problem.segments.angle_rad, problem.segments.mask()) if a1 is not None else None,
        noise_position_m=problem.segments.noise_position_m, segments=problem.segments.count,
        evaluations=problem.evaluations, correlation=correlation, covariance=covariance,
        position_before=p0[0], position_after=p1[0], problem=problem,
        angle_before=a0[0] if a0 is not None else None, angle_after=a1[0] if a1 is not None else None,
    )


RESTART_RATIO = 1.5  # a fit whose residual is above this many noise floors is tried once more


def _restart_off_bounds(problem: CartProblem, x, x0, bounds, max_iterations: int) -> np.ndarray:
    """One more least squares when the fit stopped above the noise with variables on a bound.

    Levenberg-Marquardt stalls in a box corner (measured: agent 1 of docs/calibration.md's log
    stopped at 2.9 noise floors with the cable's damping and dry friction both at 0). The
    restart puts the variables on a bound back at their initial values and keeps whichever
    result leaves the smaller residual.
    """
    lower, upper = bounds
    span = upper - lower
    on_bound = (x - lower <= 1e-6 * span) | (upper - x <= 1e-6 * span)
    seg = problem.segments
    floor = max(seg.noise_position_m, problem.count_m / np.sqrt(12.0))
    position, _ = problem.simulate(x[:, None])
    rms = _rms(position[0], seg.position_m, seg.mask())
    if rms <= RESTART_RATIO * floor or not on_bound.any():
        return x
    start = np.where(on_bound, x0, x)
    again = _least_squares(problem, start, bounds, max_iterations)
    position, _ = problem.simulate(again[:, None])
    return again if _rms(position[0], seg.position_m, seg.mask()) < rms else x


def _least_squares(problem: CartProblem, x0, bounds, max_iterations: int) -> np.ndarray:
    """mujoco.sysid.optimize (mujoco backend) where the extra is installed, else
    mujoco.minimize.least_squares: the same Levenberg-Marquardt with box bounds and a batched
    finite-difference Jacobian. Returns the fitted x (scaled)."""
    import io
    import logging

    try:
        from mujoco import sysid
    except Exception:  # noqa: BLE001 - the optional extra is missing or incomplete
        sysid = None
    quiet = io.StringIO()  # the backend prints every iteration
    if sysid is not None and hasattr(sysid, "optimize"):
        params = sysid.ParameterDict()
        for k, (v, lo, hi) in enumerate(zip(x0, *bounds)):
            params.add(sysid.Parameter(f"p{k}", nominal=v, min_value=lo, max_value=hi))

        def residual_fn(x, _params):
            return [problem.residual(np.asarray(x))], None, None

        logging.getLogger("absl").setLevel(logging.ERROR)
        _, result = sysid.optimize(params, residual_fn, optimizer="mujoco", verbose=False,
                                   max_iters=max_iterations, eps=FD_STEP, output=quiet)
        return np.asarray(result.x, dtype=float).reshape(-1)
    from mujoco import minimize

    x, _ = minimize.least_squares(x0, problem.residual, bounds=bounds, eps=FD_STEP, max_iter=max_iterations,
                                  verbose=minimize.Verbosity.SILENT, output=quiet)
    return np.asarray(x, dtype=float).reshape(-1)


def _rms(predicted: np.ndarray, measured: np.ndarray, mask: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(predicted - measured)[mask])))


def _jacobian(problem: CartProblem, x: np.ndarray, bounds) -> tuple:
    """(residual at x, forward-difference Jacobian, predicted positions and angles at x) from one
    batched rollout; a step that would leave the box goes the other way."""
    lower, upper = bounds
    n = x.size
    step = np.where(x + FD_STEP <= upper, FD_STEP, -FD_STEP)
    columns = np.column_stack([x] + [x + step[i] * np.eye(n)[i] for i in range(n)])
    position, angle = problem.simulate(columns)
    r = problem.residual_from(position, angle)
    return r[:, 0], (r[:, 1:] - r[:, :1]) / step[None, :], position[:1], (angle[:1] if angle is not None else None)


def _intervals(residual: np.ndarray, jac: np.ndarray, segments: CartSegments):
    """95 % half-widths and the covariance of the estimates (scaled units).

    The residuals of one segment are not independent (a trajectory error persists), so the
    covariance is the cluster-robust sandwich with the segments as clusters,
    H^+ (sum_s J_s^T r_s r_s^T J_s) H^+ with H = J^T J, times S / (S - n) for S segments and n
    parameters. ``mujoco.sysid.calculate_intervals`` assumes independent residuals and gave
    intervals that missed the true values on simulated logs (docs/calibration.md). A parameter
    that touches a direction the log cannot see (an eigenvalue of H below 1e-12 of the largest)
    gets an infinite interval.
    """
    mask = segments.mask()
    segment_of = np.nonzero(mask)[0]
    channels = residual.size // segment_of.size
    cluster = np.tile(segment_of, channels)
    H = jac.T @ jac
    H_plus = np.linalg.pinv(H, rcond=1e-12)
    scores = np.zeros((segments.count, jac.shape[1]))
    np.add.at(scores, cluster, jac * residual[:, None])
    count, n = segments.count, jac.shape[1]
    covariance = H_plus @ (scores.T @ scores) @ H_plus * (count / max(count - n, 1))
    eigenvalues, vectors = np.linalg.eigh(H)
    blind = eigenvalues <= 1e-12 * max(eigenvalues.max(), 1e-300)
    sees_blind = (np.abs(vectors[:, blind]) > 1e-6).any(axis=1)
    half = np.where(sees_blind, np.inf, 1.959964 * np.sqrt(np.clip(np.diag(covariance), 0.0, None)))
    return half, covariance


__all__ = ["CartProblem", "CartFit", "fit_cart", "single_cart_scenario"]
