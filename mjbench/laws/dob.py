"""A disturbance observer (DOB) on the thesis' nominal law: ``dob``.

The nominal law is thesis Table 2.1 without adaptation (``u_n = -K1 x - K2 z``, with the
reference model of eq. 2.6-2.8 and its broadcast y_r = C x_r, as :class:`ThesisLaw`). The
disturbance observer estimates the lumped *input-equivalent* disturbance d (V) that the agent's
own nominal model does not explain, and the law subtracts it:

    u = u_n + u_dob,   u_dob = sat_M(-c d_hat)    (V)                                   (1)

Model. The agent's nominal cart-axis equation (the xdot row of its own A, B; xdot found by
``context.state_names``) with d entering where the motor voltage enters:

    xdot' = a_v . x + b_v (u + d)                                                        (2)

d lumps the cart's friction, the cable's drag and any model error; since it enters through B it
is *matched*: cancelling it at the input also cancels its effect on the pendulum's rows.

Observer (Ohnishi 1987; Sariyildiz, Oh and Ohnishi 2020). In continuous time, with the
first-order Q-filter Q(s) = g / (s + g),

    d_hat = Q(s) [ (xdot' - a_v . x) / b_v - u ],                                        (3)

realized without differentiating xdot as d_hat = w + (g / b_v) xdot with
w' = -g w - g ( (g / b_v) xdot + u + (a_v . x) / b_v ). (The brief's suggested form,
d_hat = w - (g / b_v) xdot, w' = -g w + g ((g / b_v) xdot - u - a_v . x / b_v), differentiates
to d_hat' = -g d_hat - g u - g a_v . x / b_v - (g / b_v) xdot': the sign of xdot' is wrong.)

Discretization (what is implemented). The control is held over each period T, so the agent's
nominal model sampled exactly (zero-order hold: [[Ad, Bd], [0, 1]] = expm([[A, B], [0, 0]] T))
gives the sampled version of (2) with no approximation,

    xdot[k] = ad_v . x[k-1] + bd_v (u[k-1] + d),                                         (4)

ad_v, bd_v the xdot rows of Ad, Bd, for a d constant over the period. The observer is (3) on
this exact sampled model, with Q(s) discretized by the zero-order hold of its input:

    d_raw[k] = (xdot[k] - p[k-1]) / bd_v,   p[k-1] = ad_v . x[k-1] + bd_v u_a[k-1],      (5)
    d_hat[k] = alpha d_hat[k-1] + beta d_raw[k],   alpha = exp(-g T), beta = 1 - alpha.   (6)

p is the nominal model's one-step prediction of the measured velocity; d_raw is exactly d on the
nominal sampled plant, and d_hat is then exactly the sampled step response of Q:
d_hat(t_0 + m T) = d0 (1 - exp(-g m T)) for a step d0 applied over [t_0, t_0 + T) and on. This is
the same filter as (3) (beta / bd_v -> g / b_v: the same high-frequency gain on velocity
noise), but it explains the nominal sampled plant exactly, so with no disturbance d_hat stays 0
to round-off, where the continuous form discretized on its own would leave an O(T) residue.
At the first step there is no prediction yet: d_hat stays at its initial 0.

u_a is the voltage the plant received if the DAC did nothing but clip: the law's own command
clipped to +/- ``context.voltage_limit_v`` (the dispatcher clips; the law never sees what is
applied). Without that clip a saturated command would be read as a disturbance of the size of
the excess and the compensation would wind up. Actuator faults (a dead zone, a gain, a bias)
are *not* seen by the law: they show up in d_hat, which is what a DOB is for.

Settings:
    bandwidth_hz: f (Hz), the Q-filter's cut-off, g = 2 pi f (rad/s). Default 2 Hz: a DOB's
        inner loop contains the velocity measurement, here a second-order 10 Hz (zeta 0.9)
        filtered derivative of a quantized encoder, which adds ~2 zeta / w_c = 29 ms of lag; the
        bandwidth must stay well below it (the rule of thumb: 3-5 times lower), and the noise
        gain from the velocity reading to d_hat is g / b_v (about 5 V per m/s at 2 Hz). See
        docs/laws/dob.md for the measured margins (tools/dob_margins.py).
    compensation_gain: c (-), default 1.0 (full cancellation).
    max_compensation_v: M (V), |u_dob| <= M, default 5.0: at most half the DAC range, leaving
        the other half to the nominal stabilizing law. A safety bound, not a friction guess.
    reference_discretization, reference_time_scale: the nominal law's reference model, as for
        :class:`~mjbench.laws.thesis.ThesisLaw`.

Logs: ``d_hat_v`` (V), ``u_dob_v`` (V) and the nominal law's z, x_r, z_r.
"""

from __future__ import annotations

import math
import numbers

import numpy as np
import scipy.linalg

from mjbench.control.ordered import dot
from mjbench.laws.api import AgentContext, Command, Inputs, LogField, Tunable
from mjbench.laws.thesis import REFERENCE_TIME_SCALE, THESIS_FIELDS, ThesisLaw

NOMINAL_FIELDS = tuple(f for f in THESIS_FIELDS if f.name in ("z", "x_r", "z_r"))


def _finite(name: str, value, *, positive: bool = False, nonnegative: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    if positive and not value > 0.0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    if nonnegative and not value >= 0.0:
        raise ValueError(f"{name} must be >= 0, got {value!r}")
    return float(value)


def clip(value: float, limit: float) -> float:
    """value limited to [-limit, limit] by two comparisons (kernel.c does the same; NaN passes)."""
    value = -limit if value < -limit else value
    return limit if value > limit else value


def exact_zoh(A: np.ndarray, B: np.ndarray, period_s: float) -> tuple[np.ndarray, np.ndarray]:
    """(Ad (n, n), Bd (n,)): the exact zero-order-hold sampling of x' = A x + B u over period_s."""
    A = np.asarray(A, dtype=float)
    n = A.shape[0]
    M = np.zeros((n + 1, n + 1))
    M[:n, :n] = A
    M[:n, n:] = np.asarray(B, dtype=float).reshape(n, 1)
    E = scipy.linalg.expm(M * period_s)
    return E[:n, :n], E[:n, n]


class DisturbanceObserverLaw(ThesisLaw):
    """Nominal Table 2.1 law plus an Ohnishi disturbance observer (module docstring, eq. 1-6)."""

    name = "dob"
    summary = "nominal law -K1 x - K2 z minus a disturbance observer's estimate d_hat = Q(s)[model residual] (Ohnishi)"
    fields = NOMINAL_FIELDS + (
        LogField("d_hat_v", "V", "the observer's input-equivalent disturbance estimate d_hat"),
        LogField("u_dob_v", "V", "the compensation sat(-c d_hat) added to the nominal law"),
    )
    tunables = (
        Tunable("bandwidth_hz", 0.2, 5.0, log=True, description="the Q-filter's cut-off f, g = 2 pi f (Hz)"),
        Tunable("compensation_gain", 0.0, 1.5, description="c, the fraction of d_hat cancelled (-)"),
        Tunable("max_compensation_v", 0.5, 10.0, log=True, description="the bound M on |u_dob| (V)"),
        REFERENCE_TIME_SCALE,
    )
    adaptive = False

    def __init__(self, bandwidth_hz: float = 2.0, compensation_gain: float = 1.0, max_compensation_v: float = 5.0,
                 reference_discretization: str = "zoh", reference_time_scale: float = 1.0):
        super().__init__(reference_discretization, reference_time_scale=reference_time_scale)
        self.bandwidth_hz = _finite("bandwidth_hz", bandwidth_hz, positive=True)
        self.compensation_gain = _finite("compensation_gain", compensation_gain)
        self.max_compensation_v = _finite("max_compensation_v", max_compensation_v, positive=True)
        self.d_hat = 0.0
        self.u_dob = 0.0
        self.prediction = 0.0  # p[k-1] of eq. 5 (m/s)
        self.has_prediction = False
        self._settings = {"bandwidth_hz": self.bandwidth_hz, "compensation_gain": self.compensation_gain,
                          "max_compensation_v": self.max_compensation_v,
                          "reference_discretization": reference_discretization,
                          "reference_time_scale": self.reference_time_scale}

    def setup(self, context: AgentContext) -> None:
        super().setup(context)
        if "xdot" not in context.state_names:
            raise ValueError(f"law 'dob', agent {context.name!r}: its model has no state 'xdot' ({context.state_names})")
        self.velocity_index = context.state_names.index("xdot")
        T = float(context.period_s)
        Ad, Bd = exact_zoh(context.A, context.B, T)
        self.ad_v = Ad[self.velocity_index].copy()  # (n,) 1/s per state unit
        self.bd_v = float(Bd[self.velocity_index])  # m/s per V
        if not self.bd_v != 0.0:
            raise ValueError(f"law 'dob', agent {context.name!r}: the voltage does not reach xdot in one period (bd_v = 0)")
        g = 2.0 * math.pi * self.bandwidth_hz
        self.alpha = math.exp(-g * T)
        self.beta = -math.expm1(-g * T)
        self.voltage_limit = float(context.voltage_limit_v)

    def observe(self, x) -> None:
        """Eq. 5-6: d_hat from the new measured velocity and the previous period's prediction."""
        if self.has_prediction:
            raw = (float(x[self.velocity_index]) - self.prediction) / self.bd_v
            self.d_hat = self.alpha * self.d_hat + self.beta * raw

    def extra_voltage(self, inputs: Inputs) -> float:
        self.observe(inputs.measurement)
        self.u_dob = clip(-(self.compensation_gain * self.d_hat), self.max_compensation_v)
        return self.u_dob

    def step(self, inputs: Inputs) -> Command:
        command = super().step(inputs)
        applied = clip(command.voltage_v, self.voltage_limit)
        self.prediction = dot(self.ad_v, inputs.measurement) + self.bd_v * applied
        self.has_prediction = True
        return command

    def log(self) -> dict:
        agent = self.agent
        return {"z": agent.z, "x_r": agent.xr.copy(), "z_r": agent.zr, "d_hat_v": self.d_hat, "u_dob_v": self.u_dob}
