"""Short open-loop segments of a closed-loop log, each restarted from the measured state.

The voltage in a log is what was applied, whatever controller produced it. Replaying the
whole log open loop on a frictional cart drifts (a small friction error integrates into a
position error that never comes back), so the log is cut into segments of ``length_s``
(default 1 s). Each segment starts from the state estimated at its first instant and is
simulated with the logged voltage held between samples (zero-order hold at the physics
step); its predicted positions are compared with the measured ones over the segment.

The state at a segment's start: position and angle, and their rates, from a quadratic
least-squares fit to the samples within ``STATE_WINDOW_S`` around the instant (a
non-causal estimate: the log is complete). The same fits give the noise floor, the RMS of
the samples about their local quadratic (quantization and sensor noise). The LuGre
bristle state starts at 0: it settles within milliseconds (sigma_0 / sigma_1 ~ 160 1/s).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

STATE_WINDOW_S = 0.04


@dataclass(frozen=True)
class CartSegments:
    """One cart's segments, all of the same number of physics steps.

    Attributes:
        start_s: (S,) segment start times (s).
        qpos0: (S, nq) and qvel0: (S, nv) the estimated initial states (single-cart model).
        control_v: (S, nstep) the voltage at each physics step (V).
        sample_step: (S, K) the physics step after which each compared sample is taken
            (-1 pads a segment with fewer samples).
        position_m: (S, K) measured positions; angle_rad: (S, K) measured angles or None.
        noise_position_m, noise_angle_rad: the noise floors (RMS about the local fits).
    """

    start_s: np.ndarray
    qpos0: np.ndarray
    qvel0: np.ndarray
    control_v: np.ndarray
    sample_step: np.ndarray
    position_m: np.ndarray
    angle_rad: np.ndarray | None
    noise_position_m: float
    noise_angle_rad: float

    @property
    def count(self) -> int:
        return int(self.start_s.size)

    @property
    def nstep(self) -> int:
        return int(self.control_v.shape[1])

    def mask(self) -> np.ndarray:
        """(S, K) True where a sample is compared."""
        return self.sample_step >= 0


def local_fit(time_s: np.ndarray, values: np.ndarray, at_s: float, half_window_s: float):
    """(value, rate, rms about the fit) of a quadratic fitted to the samples within
    ``half_window_s`` of ``at_s`` (rate in unit/s); where the log's samples are sparser than
    that (a run log recorded every 10 ms has 3 or 4 in a 40 ms window), the 4 samples nearest to
    ``at_s`` instead."""
    lo, hi = np.searchsorted(time_s, [at_s - half_window_s, at_s + half_window_s])
    t = time_s[lo:hi] - at_s
    y = values[lo:hi]
    if t.size < 4:
        if time_s.size < 4:
            raise ValueError(f"too few samples ({time_s.size}) to fit a cart's state at a segment start")
        nearest = np.sort(np.argsort(np.abs(time_s - at_s), kind="stable")[:4])
        t = time_s[nearest] - at_s
        y = values[nearest]
    basis = np.column_stack([np.ones_like(t), t, t * t])
    coef, *_ = np.linalg.lstsq(basis, y, rcond=None)
    rms = float(np.sqrt(np.mean((basis @ coef - y) ** 2)))
    return float(coef[0]), float(coef[1]), rms


MOVING_M = 1e-4  # a segment whose measured position spans more than this is "moving"
RESTING_SHARE = 0.2  # the share of a limited budget of segments given to carts at rest


def _informative(time, position, starts_s, length_s: float, count: int) -> np.ndarray:
    """``count`` of the candidate starts: RESTING_SHARE of them spread evenly over the segments
    where the cart stays put (what holds it there: static friction, the cable), the rest spread
    evenly over those where it moves (what the dynamics reveal)."""
    lo = np.searchsorted(time, starts_s)
    hi = np.searchsorted(time, starts_s + length_s, side="right")
    span = np.array([np.ptp(position[a:b]) if b > a else 0.0 for a, b in zip(lo, hi)])
    moving, resting = np.flatnonzero(span > MOVING_M), np.flatnonzero(span <= MOVING_M)
    n_rest = min(resting.size, int(round(RESTING_SHARE * count)))
    n_move = min(moving.size, count - n_rest)
    n_rest = min(resting.size, count - n_move)

    def spread(indices, n):
        return indices[np.linspace(0, indices.size - 1, n).round().astype(int)] if n else indices[:0]

    return starts_s[np.sort(np.concatenate([spread(moving, n_move), spread(resting, n_rest)]))]


def cut_segments(log_time_s, cart_log, cart_index, timestep_s: float, length_s: float,
                 nq: int, nv: int, max_segments: int | None = None) -> CartSegments:
    """Cut one cart's log into segments of ``length_s`` (see the module docstring).

    Args:
        log_time_s: (T,) sample times (s).
        cart_log: the cart's :class:`~mjbench.calibrate.measured.CartLog`.
        cart_index: the cart's :class:`~mjbench.platform.builder.CartIndex` in the single-cart model.
        timestep_s: the physics timestep (s).
        length_s: the segment length (s).
        nq, nv: the single-cart model's sizes.
        max_segments: keep at most this many (:func:`_informative` chooses them).
    """
    time = np.asarray(log_time_s, dtype=float)
    half = STATE_WINDOW_S / 2
    nstep = int(round(length_s / timestep_s))
    first, last = time[0] + half, time[-1] - length_s
    starts_s = np.arange(first, last + 1e-12, length_s) if last >= first else np.zeros(0)
    if max_segments is not None and starts_s.size > max_segments:
        starts_s = _informative(time, cart_log.position_m, starts_s, length_s, max_segments)
    if starts_s.size == 0:
        raise ValueError(f"the log ({time[-1] - time[0]:.3g} s) is shorter than one segment ({length_s:g} s)")
    per_segment = []
    noise_x, noise_a = [], []
    for t0 in starts_s:
        lo = int(np.searchsorted(time, t0, side="left"))
        hi = int(np.searchsorted(time, t0 + length_s, side="right"))
        steps = np.round((time[lo:hi] - t0) / timestep_s).astype(int) - 1
        keep = (steps >= 0) & (steps < nstep)
        x0, v0, rx = local_fit(time, cart_log.position_m, t0, half)
        noise_x.append(rx)
        qpos0, qvel0 = np.zeros(nq), np.zeros(nv)
        qpos0[cart_index.slide_qpos], qvel0[cart_index.slide_dof] = x0, v0
        angles = None
        if cart_log.angle_rad is not None:
            a0, w0, ra = local_fit(time, cart_log.angle_rad, t0, half)
            noise_a.append(ra)
            qpos0[cart_index.hinge_qpos], qvel0[cart_index.hinge_dof] = a0, w0
            angles = cart_log.angle_rad[lo:hi][keep]
        # zero-order hold: step j (from t0 + j dt) applies the last sample at or before its start
        step_times = t0 + np.arange(nstep) * timestep_s
        held = np.clip(np.searchsorted(time, step_times + 1e-9 * timestep_s, side="right") - 1, 0, time.size - 1)
        per_segment.append((t0, qpos0, qvel0, cart_log.voltage_v[held], steps[keep],
                            cart_log.position_m[lo:hi][keep], angles))
    width = max(item[4].size for item in per_segment)

    def padded(k, fill):
        out = np.full((len(per_segment), width), fill, dtype=float if fill != -1 else int)
        for s, item in enumerate(per_segment):
            out[s, : item[k].size] = item[k]
        return out

    return CartSegments(
        start_s=np.array([item[0] for item in per_segment]),
        qpos0=np.stack([item[1] for item in per_segment]),
        qvel0=np.stack([item[2] for item in per_segment]),
        control_v=np.stack([item[3] for item in per_segment]),
        sample_step=padded(4, -1),
        position_m=padded(5, np.nan),
        angle_rad=padded(6, np.nan) if cart_log.angle_rad is not None else None,
        noise_position_m=float(np.sqrt(np.mean(np.square(noise_x)))),
        noise_angle_rad=float(np.sqrt(np.mean(np.square(noise_a)))) if noise_a else float("nan"),
    )


__all__ = ["CartSegments", "cut_segments", "local_fit", "STATE_WINDOW_S"]
