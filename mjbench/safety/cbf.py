"""A control barrier function (CBF) safety filter per agent: end stops and spacing.

Each control tick, agent i's law asks for the voltage u_law. The filter returns the voltage
closest to it that satisfies every barrier condition below, derived from the agent's own
*nominal* model (the design model's parameters, eq. 2.21-2.24, without the linearization:
:mod:`mjbench.safety.model`): the cart's acceleration is modelled as

    a_i = f_i(s_i) + b_i(s_i) u,   b_i > 0   (m/s^2)

with s_i the agent's own readings ([x, theta, xdot, thetadot] or [x, xdot], after sensor
faults: a frozen encoder blinds the end-stop constraints of that cart), except the cart's
velocity xdot_i: the filter differentiates the position reading itself with a first-order
derivative filter at ``velocity_cutoff_hz`` (50 Hz: about 3 ms of lag), since the encoders'
own velocity filter (Quanser's 10 Hz second-order one) lags about 30 ms, which at speed is
centimetres of late braking.

A distance d >= 0 to a boundary (m) has relative degree 2 in u; the filter uses the
braking-distance barrier of Ames et al.'s adaptive cruise control example (IEEE TAC 2017,
Sec. V: the "force-feasible" barrier), which has relative degree 1 and accounts for what the
actuator can do: with the closing speed w = -d' (m/s) and a braking deceleration a_b (m/s^2)
that the voltage limit can always produce,

    h = d - max(w, 0)^2 / (2 a_b),       condition  h' >= -alpha h      (alpha in 1/s).

For w <= 0 (not closing) the condition holds without constraining u. For w > 0, with the
closing acceleration w' (m/s^2), h' = -w - (w / a_b) w', so the condition reads

    w' <= A(d, w) = a_b (alpha h - w) / w.

A is very large far from the boundary, so the filter leaves the law alone until the cart
must start braking to stop at the margin, and then asks for at most a_b of deceleration
(the filter stays feasible within the voltage limit; Ames et al.'s h_F argument).

* End stops. x_i = start_i + reading, the cart body's half-length l_i / 2, the track's
  half-length L / 2 and the margin m: d_R = (L/2 - m - l_i/2) - x_i with w = xdot_i, and
  d_L = x_i + (L/2 - m - l_i/2) with w = -xdot_i:

      a_i <= A(d_R, xdot_i),    a_i >= -A(d_L, -xdot_i).

* Spacing to the carts beside it on the track (by position, not the communication graph),
  from the track's range sensor between each adjacent pair: gap g (m) and its filtered rate
  g' (m/s), d = g - s_min, w = -g'. Both carts brake, so the pair's barrier uses 2 a_b, and
  its condition w' <= 2 a_b (alpha h - w) / w is split in half between the two carts (Wang,
  Ames and Egerstedt, IEEE TRO 2017), so that each enforces its half without knowing the
  other's command: with the neighbour on the right a_i <= a_b (alpha h - w) / w, with the
  neighbour on the left a_i >= -a_b (alpha h - w) / w. A neighbour at (or past) its own end
  margin on the far side cannot give its half, so then this cart takes the pair's whole
  condition (twice its half): where the neighbour is is this cart's position, the gap and the
  two bodies.

The minimal change is the 1-D quadratic program min (u - u_law)^2 subject to
lo <= (a_i - f_i) / b_i <= hi and |u| <= V (the voltage limit), whose solution is the clip of
u_law to [lo, hi], then to [-V, V]. When the barrier bounds conflict (lo > hi) the filter
keeps an end stop's bound over a spacing bound (the stop is a wall; the neighbour brakes too),
and between two spacing bounds (squeezed between two carts) takes the midpoint (lo + hi) / 2,
which violates both by the same amount; either way it counts the tick as infeasible. A NaN command or reading passes unchanged (the run's watch stops the run on it).
Where no bound binds, the law's voltage passes as the same Python float: a run the filter
never acts on is the same bit for bit as without it.

The filter does not prevent a pendulum from falling (no angle constraint): docs/safety.md.

References: A. D. Ames, X. Xu, J. W. Grizzle, P. Tabuada, "Control Barrier Function Based
Quadratic Programs for Safety Critical Systems", IEEE TAC 62(8), 2017; A. D. Ames et al.,
"Control Barrier Functions: Theory and Applications", ECC 2019; Q. Nguyen, K. Sreenath,
"Exponential Control Barrier Functions for Enforcing High Relative-Degree Safety-Critical
Constraints", ACC 2016 (the higher-order alternative, docs/safety.md); L. Wang, A. D. Ames,
M. Egerstedt, "Safety Barrier Certificates for Collisions-Free Multirobot Systems", IEEE TRO
33(3), 2017.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mjbench.adverse.monitors import Event
from mjbench.platform.parts import PlantParts
from mjbench.platform.sensors import DerivativeFilter, quantize_floats
from mjbench.safety.model import CartAcceleration
from mjbench.safety.parts import FilterParts

# the constraints, by the index the filter reports them with (kernel.c keeps the same order)
CONSTRAINTS = ("right_stop", "left_stop", "spacing_right", "spacing_left", "squeezed")


@dataclass(frozen=True)
class SafetyEpisode:
    """One episode of the filter's action on one agent: from ``start_s`` to ``end_s`` (s), the
    constraint that bound first (one of :data:`CONSTRAINTS`, the neighbour named for spacing)."""

    agent: str
    start_s: float
    end_s: float
    constraint: str

    def to_dict(self) -> dict:
        return {"agent": self.agent, "start_s": self.start_s, "end_s": self.end_s, "constraint": self.constraint}


class CbfSafetyFilter:
    """The CBF filter of every agent of one run (see the module docstring).

    Args:
        parts: the filter's settings.
        plant: the plant's parts (track length, each cart's parameters and start).
        carts: the compiled plant's cart indices (:class:`mjbench.platform.builder.CartIndex`),
            in the dispatcher's agent order: where each cart's slide joint is, for the range
            sensor's reading of the true gap and the statistics of the true margins.
        period_s: the control period T (s).
        voltage_limit_v: V (V), the DAC's limit.
        seed: the scenario's seed (the range sensors' noise has its own generator).

    Attributes:
        names: the agents, in order; events: the ``safety_filter_active`` events so far.
    """

    def __init__(self, parts: FilterParts, plant: PlantParts, carts, period_s: float, voltage_limit_v: float,
                 seed: int = 0):
        self.parts = parts
        self.names = tuple(cart.name for cart in carts)
        self.period_s = float(period_s)
        self.voltage_limit_v = float(voltage_limit_v)
        self.alpha = float(parts.class_k_gain_per_s)
        self.brake = float(parts.braking_m_s2)
        by_name = {cart.name: cart for cart in plant.carts}
        half_track = 0.5 * plant.track_length_m
        self.models = []
        self.starts, self.half_lengths, self.upper_x = [], [], []
        for cart in carts:
            part = by_name[cart.name]
            self.models.append(CartAcceleration(part.cart, plant.motor, part.pendulum, plant.gravity_m_s2))
            self.starts.append(float(part.position_m))
            self.half_lengths.append(0.5 * float(part.cart.length_m))
            self.upper_x.append(half_track - parts.end_margin_m - 0.5 * float(part.cart.length_m))
        self.half_track_m = half_track
        self.slide_qpos = [int(cart.slide_qpos) for cart in carts]
        # the carts in track order (by start) and the adjacent pairs (left index, right index)
        order = sorted(range(len(carts)), key=lambda k: self.starts[k])
        self.pairs = list(zip(order[:-1], order[1:]))
        self.right_pair = [None] * len(carts)  # the pair this cart is the left one of
        self.left_pair = [None] * len(carts)
        for p, (left, right) in enumerate(self.pairs):
            self.right_pair[left] = p
            self.left_pair[right] = p
        self.spacing = parts.spacing_m is not None
        sensor = parts.range_sensor
        if self.spacing and sensor is None:
            raise ValueError("a spacing constraint needs the range sensor (FilterParts.range_sensor)")
        self.resolution_m = sensor.resolution_m if sensor is not None else 0.0
        self.noise_std_m = sensor.noise_std_m if sensor is not None else 0.0
        self.rate_filter = DerivativeFilter(sensor.rate_filter_cutoff_hz if sensor else 10.0, self.period_s,
                                            max(1, len(self.pairs)))
        self.rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x5AFE]))
        n = len(carts)
        self.velocity_filter = DerivativeFilter(parts.velocity_cutoff_hz, self.period_s, n)
        self.velocities_m_s = [0.0] * n
        self.gaps_m = [math.nan] * len(self.pairs)
        self.gap_rates_m_s = [0.0] * len(self.pairs)
        self.active_ticks = [0] * n
        self.infeasible_ticks = [0] * n
        self.ticks = 0
        self.integral_v_s = [0.0] * n
        self.max_change_v = [0.0] * n
        self.min_end_margin_m = [math.inf] * n
        self.min_spacing_m = [math.inf] * n
        self.episodes: list[SafetyEpisode] = []
        self._open = [None] * n  # per agent: [start_s, last_active_s, constraint] of the open episode
        self.events: list[Event] = []
        self.active = [False] * n  # acted at the latest tick

    # --- the range sensors ---------------------------------------------------------

    def _true_positions(self, data) -> list[float]:
        qpos = data.qpos
        return [start + float(qpos[i]) for start, i in zip(self.starts, self.slide_qpos)]

    def _true_gaps(self, x: list[float]) -> list[float]:
        h = self.half_lengths
        return [(x[r] - h[r]) - (x[l] + h[l]) for l, r in self.pairs]

    def reset(self, data) -> None:
        """Start the range sensors' rate filters at rest on the initial gaps (call at the run's start)."""
        if self.pairs:
            gaps = self._read_gaps(self._true_gaps(self._true_positions(data)))
            self.rate_filter.reset(np.array(gaps))
            self.gaps_m = gaps
            self.gap_rates_m_s = [0.0] * len(self.pairs)

    def _read_gaps(self, true_gaps: list[float]) -> list[float]:
        if not self.spacing:
            return list(true_gaps)
        if self.noise_std_m > 0.0:
            noise = self.rng.standard_normal(len(true_gaps)).tolist()
            true_gaps = [g + self.noise_std_m * e for g, e in zip(true_gaps, noise)]
        return quantize_floats(true_gaps, [self.resolution_m] * len(true_gaps))

    # --- the filter ------------------------------------------------------------------

    def apply(self, t: float, data, readings, commanded: list[float]) -> list[float]:
        """The filtered voltages (V, one per agent) at the tick starting at ``t`` (s).

        ``readings``: every agent's readings after sensor faults (the laws' ``inputs.own``);
        ``commanded``: the laws' voltages (V). Updates the statistics, episodes and events."""
        x_true = self._true_positions(data)
        true_gaps = self._true_gaps(x_true)
        if self.spacing and self.pairs:
            self.gaps_m = self._read_gaps(true_gaps)
            self.gap_rates_m_s = self.rate_filter.update_floats(self.gaps_m)
        positions = [float(r[0]) for r in readings]
        if self.ticks == 0:  # at rest on the first readings (no derivative kick)
            self.velocity_filter.reset(positions)
        self.velocities_m_s = self.velocity_filter.update_floats(positions)
        self.ticks += 1
        out = list(commanded)
        limit = self.voltage_limit_v
        for k, u in enumerate(commanded):
            self._margins(k, x_true, true_gaps)
            s = readings[k]
            v = self.velocities_m_s[k]
            f, b = self.models[k].coefficients(s, v)
            x = self.starts[k] + float(s[0])
            if not (math.isfinite(u) and math.isfinite(f) and math.isfinite(x) and math.isfinite(v)):
                self.active[k] = False
                continue
            hi, lo = math.inf, -math.inf
            hi_name = lo_name = 0
            if v > 0.0:
                hi = (self._allowed(self.upper_x[k] - x, v, self.brake) - f) / b
            elif v < 0.0:
                lo, lo_name = (-self._allowed(x + self.upper_x[k], -v, self.brake) - f) / b, 1
            if self.spacing:
                p = self.right_pair[k]
                if p is not None and self.gap_rates_m_s[p] < 0.0:
                    j = self.pairs[p][1]  # at its right wall, the neighbour cannot give its half
                    pinned = self.upper_x[j] - (x + self.half_lengths[k] + self.gaps_m[p] + self.half_lengths[j]) <= 0.0
                    bound = ((2.0 if pinned else 1.0) * self._pair_allowed(p) - f) / b
                    if bound < hi:
                        hi, hi_name = bound, 2
                p = self.left_pair[k]
                if p is not None and self.gap_rates_m_s[p] < 0.0:
                    j = self.pairs[p][0]
                    pinned = (x - self.half_lengths[k] - self.gaps_m[p] - self.half_lengths[j]) + self.upper_x[j] <= 0.0
                    bound = (-(2.0 if pinned else 1.0) * self._pair_allowed(p) - f) / b
                    if bound > lo:
                        lo, lo_name = bound, 3
            clipped = -limit if u < -limit else limit if u > limit else u
            if lo <= clipped <= hi:
                self.active[k] = False
                continue
            if lo > hi and (hi_name == 0) != (lo_name == 1):
                # an end stop against a spacing bound: the stop is a wall, the neighbour brakes too
                target, which = (hi, 0) if hi_name == 0 else (lo, 1)
                self.infeasible_ticks[k] += 1
            elif lo > hi:
                target, which = 0.5 * (lo + hi), 4
                self.infeasible_ticks[k] += 1
            elif clipped > hi:
                target, which = hi, hi_name
            else:
                target, which = lo, lo_name
            target = -limit if target < -limit else limit if target > limit else target
            if target == clipped:  # the bound lies beyond the voltage limit: nothing more to do
                self.active[k] = False
                continue
            out[k] = target
            self._acted(k, t, abs(target - clipped), which)
        return out

    def _allowed(self, d: float, w: float, brake: float) -> float:
        """A(d, w) = a_b (alpha h - w) / w with h = d - w^2 / (2 a_b): the largest closing
        acceleration (m/s^2) the barrier allows at distance d (m) and closing speed w > 0 (m/s)."""
        h = d - w * w / (2.0 * brake)
        return brake * (self.alpha * h - w) / w

    def _pair_allowed(self, p: int) -> float:
        """Each cart's half of pair p's allowed closing acceleration (m/s^2): the pair brakes at 2 a_b."""
        w = -self.gap_rates_m_s[p]
        return 0.5 * self._allowed(self.gaps_m[p] - self.parts.spacing_m, w, 2.0 * self.brake)

    def _margins(self, k: int, x_true: list[float], true_gaps: list[float]) -> None:
        half = self.half_lengths[k]
        margin = self.half_track_m - half - abs(x_true[k])
        if margin < self.min_end_margin_m[k]:
            self.min_end_margin_m[k] = margin
        for p in (self.right_pair[k], self.left_pair[k]):
            if p is not None and true_gaps[p] < self.min_spacing_m[k]:
                self.min_spacing_m[k] = true_gaps[p]

    def _constraint_name(self, k: int, which: int) -> str:
        if which == 2:
            return f"spacing to {self.names[self.pairs[self.right_pair[k]][1]]}"
        if which == 3:
            return f"spacing to {self.names[self.pairs[self.left_pair[k]][0]]}"
        return CONSTRAINTS[which]

    def _acted(self, k: int, t: float, change: float, which: int) -> None:
        self.active[k] = True
        self.active_ticks[k] += 1
        self.integral_v_s[k] += change * self.period_s
        if change > self.max_change_v[k]:
            self.max_change_v[k] = change
        episode = self._open[k]
        if episode is not None and t - episode[1] <= self.parts.episode_gap_s + 1e-9:
            episode[1] = t
            return
        if episode is not None:
            self._close(k)
        name = self._constraint_name(k, which)
        self._open[k] = [t, t, name]
        self.events.append(Event(round(t, 9), "safety_filter_active", self.names[k],
                                 f"{name} bound: the law's voltage changed by {change:.3f} V"))

    def _close(self, k: int) -> None:
        start, last, name = self._open[k]
        self.episodes.append(SafetyEpisode(self.names[k], round(start, 9), round(last + self.period_s, 9), name))
        self._open[k] = None

    # --- what it did -----------------------------------------------------------------

    def all_episodes(self) -> list[SafetyEpisode]:
        """The closed episodes and the open ones (ending at their latest action), by start time."""
        open_now = [SafetyEpisode(self.names[k], round(e[0], 9), round(e[1] + self.period_s, 9), e[2])
                    for k, e in enumerate(self._open) if e is not None]
        return sorted(self.episodes + open_now, key=lambda e: (e.start_s, e.agent))

    def report(self) -> dict:
        """What the filter did, per agent (metrics.json's ``safety_filter``): time active (s) and
        its fraction of the ticks run, the integral of |u_filtered - u_law| (V s), the largest
        change (V), the episodes, the ticks with conflicting bounds, and the smallest true end
        margin and spacing reached (m, between the cart bodies)."""
        T = self.period_s
        agents = {}
        episodes = self.all_episodes()
        for k, name in enumerate(self.names):
            spacing = self.min_spacing_m[k]
            agents[name] = {
                "interventions_time_s": self.active_ticks[k] * T,
                "interventions_fraction": self.active_ticks[k] / self.ticks if self.ticks else 0.0,
                "interventions_integral_v_s": self.integral_v_s[k],
                "interventions_max_change_v": self.max_change_v[k],
                "interventions_episodes": sum(1 for e in episodes if e.agent == name),
                "infeasible_time_s": self.infeasible_ticks[k] * T,
                "min_end_margin_m": self.min_end_margin_m[k] if self.ticks else None,
                "min_spacing_m": spacing if math.isfinite(spacing) else None,
            }
        return {
            "kind": "cbf",
            "settings": self.parts.settings(),
            "interventions_time_s": sum(a["interventions_time_s"] for a in agents.values()),
            "interventions_episodes": len(episodes),
            "agents": agents,
            "episodes": [e.to_dict() for e in episodes],
        }
