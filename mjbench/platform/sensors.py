"""Sensors as on the IP02 hardware: quantized encoders and derivative-filter velocities.

The controller never reads MuJoCo's exact state. Each control period it receives, per cart,

* the cart position from an encoder with resolution ``cart_encoder_m_per_count``
  (22.7485 um/count) and the pendulum angle from one with 2 pi / 4096 rad/count; a reading
  is the nearest whole count times the resolution, relative to the zero at start-up;
* velocities from the derivative filter H(s) = w_c s / (s + w_c) applied to the quantized
  positions, discretized with the bilinear (Tustin) rule at the control period T:

      v[k] = a v[k-1] + b (p[k] - p[k-1]),  a = (2 - w_c T) / (2 + w_c T),  b = 2 w_c / (2 + w_c T);

  or, with ``velocity_filter_order: 2``, the second-order derivative filter
  H(s) = w_c^2 s / (s^2 + 2 zeta w_c s + w_c^2) (zeta = ``velocity_filter_damping``), the form
  common in Quanser's lab material, discretized the same way (k = 2 / T,
  D = k^2 + 2 zeta w_c k + w_c^2):

      v[k] = b0 (p[k] - p[k-2]) - a1 v[k-1] - a2 v[k-2],
      b0 = w_c^2 k / D,  a1 = 2 (w_c^2 - k^2) / D,  a2 = (k^2 - 2 zeta w_c k + w_c^2) / D.

With ``ideal: true`` (the nominal plant) the exact positions and velocities pass through.
"""

from __future__ import annotations

import math
import operator
import struct

import numpy as np


def quantize(value: np.ndarray | float, resolution: float) -> np.ndarray:
    """The encoder reading: nearest whole count of ``resolution`` (same unit as ``value``)."""
    return np.floor(np.asarray(value, dtype=float) / resolution + 0.5) * resolution


class DerivativeFilter:
    """Bilinear discretization of H(s) = w_c s / (s + w_c) acting on a vector of positions.

    The state is kept as Python floats: the sensors feed it once per control tick with
    :meth:`update_floats` (no numpy call); :meth:`update` is the same arithmetic on arrays.

    Args:
        cutoff_hz: corner frequency f_c (Hz), w_c = 2 pi f_c.
        period_s: sample period T (s).
        size: number of channels filtered in parallel.
    """

    def __init__(self, cutoff_hz: float, period_s: float, size: int):
        wc = 2.0 * math.pi * cutoff_hz
        self.a = (2.0 - wc * period_s) / (2.0 + wc * period_s)
        self.b = 2.0 * wc / (2.0 + wc * period_s)
        self._previous_input = [0.0] * size
        self._output = [0.0] * size

    def reset(self, initial_input: np.ndarray) -> None:
        """Start at rest on ``initial_input`` (no derivative kick at the first sample)."""
        self._previous_input = _float_list(initial_input)
        self._output = [0.0] * len(self._previous_input)

    def update(self, position: np.ndarray) -> np.ndarray:
        """Feed one sample; return the velocity estimate (unit of ``position`` per second)."""
        return np.array(self.update_floats(_float_list(position)))

    def update_floats(self, position: list[float]) -> list[float]:
        """:meth:`update` on a list of floats: v[k] = a v[k-1] + b (p[k] - p[k-1]), per channel."""
        a, b = self.a, self.b
        self._output = [a * v + b * (p - p1) for v, p, p1 in zip(self._output, position, self._previous_input)]
        self._previous_input = list(position)
        return list(self._output)

    def frequency_response(self, frequency_hz: float, period_s: float) -> complex:
        """H(e^{j w T}) of the discrete filter, for tests and documentation."""
        z = complex(math.cos(2 * math.pi * frequency_hz * period_s), math.sin(2 * math.pi * frequency_hz * period_s))
        return self.b * (z - 1.0) / (z - self.a)


class SecondOrderDerivativeFilter:
    """Bilinear discretization of H(s) = w_c^2 s / (s^2 + 2 zeta w_c s + w_c^2) on a vector of
    positions (coefficients in the module docstring); state in Python floats, like
    :class:`DerivativeFilter`.

    Args:
        cutoff_hz: natural frequency f_c (Hz), w_c = 2 pi f_c.
        damping: zeta (dimensionless).
        period_s: sample period T (s).
        size: number of channels filtered in parallel.
    """

    def __init__(self, cutoff_hz: float, damping: float, period_s: float, size: int):
        wc = 2.0 * math.pi * cutoff_hz
        k = 2.0 / period_s
        D = k * k + 2.0 * damping * wc * k + wc * wc
        self.b0 = wc * wc * k / D
        self.a1 = 2.0 * (wc * wc - k * k) / D
        self.a2 = (k * k - 2.0 * damping * wc * k + wc * wc) / D
        self._p1 = [0.0] * size
        self._p2 = [0.0] * size
        self._v1 = [0.0] * size
        self._v2 = [0.0] * size

    def reset(self, initial_input: np.ndarray) -> None:
        """Start at rest on ``initial_input`` (no derivative kick at the first samples)."""
        self._p1 = _float_list(initial_input)
        self._p2 = list(self._p1)
        self._v1 = [0.0] * len(self._p1)
        self._v2 = [0.0] * len(self._p1)

    def update(self, position: np.ndarray) -> np.ndarray:
        """Feed one sample; return the velocity estimate (unit of ``position`` per second)."""
        return np.array(self.update_floats(_float_list(position)))

    def update_floats(self, position: list[float]) -> list[float]:
        """:meth:`update` on a list of floats: v[k] = b0 (p[k] - p[k-2]) - a1 v[k-1] - a2 v[k-2]."""
        b0, a1, a2 = self.b0, self.a1, self.a2
        output = [b0 * (p - p2) - a1 * v1 - a2 * v2 for p, p2, v1, v2 in zip(position, self._p2, self._v1, self._v2)]
        self._p2, self._p1 = self._p1, list(position)
        self._v2, self._v1 = self._v1, output
        return list(output)

    def frequency_response(self, frequency_hz: float, period_s: float) -> complex:
        """H(e^{j w T}) of the discrete filter, for tests and documentation."""
        w = 2 * math.pi * frequency_hz * period_s
        zi = complex(math.cos(w), -math.sin(w))  # z^-1
        return self.b0 * (1.0 - zi * zi) / (1.0 + self.a1 * zi + self.a2 * zi * zi)


def _float_list(values) -> list[float]:
    """A vector of positions as a list of Python floats (the filters' state)."""
    return np.asarray(values, dtype=float).reshape(-1).tolist()


def velocity_filter(config, period_s: float, size: int):
    """The scenario's velocity filter (``SensorConfig``): first or second order."""
    if config.velocity_filter_order == 2:
        return SecondOrderDerivativeFilter(config.velocity_filter_cutoff_hz, config.velocity_filter_damping, period_s, size)
    return DerivativeFilter(config.velocity_filter_cutoff_hz, period_s, size)


class CartSensors:
    """All carts' encoders and velocity filters, read once per control tick.

    ``measure`` returns, per cart, the state vector the controller sees in the design
    model's order: [x, theta, xdot, thetadot] for a pendulum cart, [x, xdot] for a bare cart.

    A tick's arithmetic is done on Python floats (a handful of channels: cheaper than numpy's
    per-call cost), with the same IEEE operations in the same order as the array formulas
    (:func:`quantize`, the filters' ``update``), so the readings are the same bit for bit.

    Args:
        carts: the plant's :class:`~mjbench.platform.builder.CartIndex` entries.
        config: the scenario's :class:`~mjbench.scenario.schema.SensorConfig`.
        period_s: the control period (s), the filters' sample time.
    """

    def __init__(self, carts, config, period_s: float):
        self.ideal = config.ideal
        position_qpos, velocity_dofs, resolutions, slices = [], [], [], []
        for cart in carts:
            start = len(position_qpos)
            position_qpos.append(cart.slide_qpos)
            velocity_dofs.append(cart.slide_dof)
            resolutions.append(config.cart_encoder_m_per_count)
            if cart.has_pendulum:
                position_qpos.append(cart.hinge_qpos)
                velocity_dofs.append(cart.hinge_dof)
                resolutions.append(config.pendulum_encoder_rad_per_count)
            slices.append(slice(start, len(position_qpos)))
        self.position_qpos = np.array(position_qpos)
        self.velocity_dofs = np.array(velocity_dofs)
        self.resolutions = np.array(resolutions)
        self.slices = slices
        self.filter = velocity_filter(config, period_s, len(position_qpos))
        # for the per-tick path: pickers of plain floats, and each cart's reading as a run of
        # [positions..., velocities...] (its positions, then its velocities)
        channels = len(position_qpos)
        self._resolution_floats = [float(r) for r in resolutions]
        self._pick_positions = picker([int(i) for i in position_qpos])
        self._pick_velocities = picker([int(i) for i in velocity_dofs])
        order = [[*range(s.start, s.stop), *range(channels + s.start, channels + s.stop)] for s in slices]
        self._pick_readings = picker([i for part in order for i in part])
        self._pack_readings = struct.Struct(f"{2 * channels}d").pack
        bounds = np.cumsum([0] + [len(part) for part in order]).tolist()
        self._reading_slices = [slice(a, b) for a, b in zip(bounds[:-1], bounds[1:])]
        self._split_readings = picker(self._reading_slices)  # readings -> tuple of each cart's view
        self._views = (None, None, None)  # (data, qpos, qvel) memoryviews, made once per MjData (see _state_views)

    def reset(self, data) -> None:
        """Zero the encoders' filters at the present positions (called at the start of a run)."""
        self.filter.reset(self._positions(data))

    def _positions(self, data) -> np.ndarray:
        exact = data.qpos[self.position_qpos]
        return exact.copy() if self.ideal else np.floor(exact / self.resolutions + 0.5) * self.resolutions

    def channel_index(self, names) -> dict:
        """``{agent: {"position": i, "angle": j}}``: where each encoder sits in the readings vector."""
        index = {}
        for name, part in zip(names, self.slices):
            channels = {"position": part.start}
            if part.stop - part.start == 2:
                channels["angle"] = part.start + 1
            index[name] = channels
        return index

    def _state_views(self, data):
        """``data.qpos`` and ``data.qvel`` as memoryviews of MuJoCo's buffers, made once per MjData.

        Indexing a memoryview gives Python floats without a numpy call; making the numpy views
        (``data.qpos``) each tick would cost more than reading the few channels.
        """
        views = self._views
        if views[0] is not data:
            views = self._views = (data, data.qpos.data, data.qvel.data)
        return views[1], views[2]

    def _readings(self, data, corrupt) -> tuple:
        """Every cart's reading, one after the other (cart order), as floats; advances the filters once."""
        qpos, qvel = self._state_views(data)
        positions = self._pick_positions(qpos)
        if not self.ideal:
            positions = self._quantized(positions)
        if corrupt is not None:
            positions = corrupt(np.array(positions)).tolist()
        if self.ideal:
            velocities = self._pick_velocities(qvel)
        else:
            velocities = self.filter.update_floats(positions)
        return self._pick_readings((*positions, *velocities))

    def _quantized(self, exact) -> list[float]:
        """:func:`quantize` of every channel: the nearest whole count, times the resolution."""
        try:
            return [math.floor(x / r + 0.5) * r for x, r in zip(exact, self._resolution_floats)]
        except (ValueError, OverflowError):  # a NaN or infinite position (math.floor refuses it, numpy's passes it on)
            return (np.floor(np.array(exact) / self.resolutions + 0.5) * self.resolutions).tolist()

    def measure(self, data, corrupt=None) -> list[np.ndarray]:
        """One reading per cart (see class docstring); advances the velocity filters once.

        ``corrupt(readings) -> readings`` (optional) changes the encoder readings (an array in
        the channel order of :meth:`channel_index`) before the velocity filter, e.g. sensor faults.
        """
        readings = self._readings(data, corrupt)
        return [np.array(readings[part]) for part in self._reading_slices]

    def measure_readonly(self, data, corrupt=None) -> tuple[np.ndarray, ...]:
        """:meth:`measure` as read-only arrays, what the dispatcher hands the laws.

        They are views of one fresh immutable buffer (``np.frombuffer`` of ``bytes``): no law
        can write into a reading, nor make one writeable, and a reading kept from an earlier
        tick never changes. One numpy call per tick instead of one per cart.
        """
        readings = np.frombuffer(self._pack_readings(*self._readings(data, corrupt)))
        return self._split_readings(readings)


def picker(keys):
    """``values -> tuple(values[k] for k in keys)``: operator.itemgetter (one C call), also for 0 or 1 key
    (the sensors' and the dispatcher's gathers of readings and messages)."""
    if len(keys) >= 2:
        return operator.itemgetter(*keys)
    if len(keys) == 1:
        only = keys[0]
        return lambda values: (values[only],)
    return lambda values: ()
