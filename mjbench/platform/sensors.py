"""Sensors as on the IP02 hardware: quantized encoders and derivative-filter velocities.

The controller never reads MuJoCo's exact state. Each control period it receives, per cart,

* the cart position from an encoder with resolution ``cart_encoder_m_per_count``
  (22.7485 um/count) and the pendulum angle from one with 2 pi / 4096 rad/count; a reading
  is the nearest whole count times the resolution, relative to the zero at start-up;
* velocities from a derivative filter applied to the quantized positions. The default
  (``velocity_filter_order: 2``) is the filter of Quanser's IP02 set-up scripts
  (SETUP_IP02_SIP: w_c = 2 pi 10 rad/s, zeta = 0.9), the thesis' "derivative filters provided
  by the manufacturer", H(s) = w_c^2 s / (s^2 + 2 zeta w_c s + w_c^2), discretized with the
  bilinear (Tustin) rule at the control period T (k = 2 / T, D = k^2 + 2 zeta w_c k + w_c^2):

      v[k] = b0 (p[k] - p[k-2]) - a1 v[k-1] - a2 v[k-2],
      b0 = w_c^2 k / D,  a1 = 2 (w_c^2 - k^2) / D,  a2 = (k^2 - 2 zeta w_c k + w_c^2) / D;

  or, with ``velocity_filter_order: 1``, H(s) = w_c s / (s + w_c), discretized the same way:

      v[k] = a v[k-1] + b (p[k] - p[k-1]),  a = (2 - w_c T) / (2 + w_c T),  b = 2 w_c / (2 + w_c T).

  Each channel (a cart position or a pendulum angle) has its own w_c: the sensors'
  ``cart_velocity_filter_cutoff_hz`` / ``pendulum_velocity_filter_cutoff_hz``, or the common
  ``velocity_filter_cutoff_hz``, resolved into :class:`~mjbench.platform.parts.SensorParts`
  (:func:`channel_cutoffs_hz`).

With ``ideal: true`` (the nominal plant) the exact positions and velocities pass through.
"""

from __future__ import annotations

import math
import operator
import struct

import numpy as np

from mjbench.platform.parts import SensorParts


def quantize(value: np.ndarray | float, resolution: float) -> np.ndarray:
    """The encoder reading: nearest whole count of ``resolution`` (same unit as ``value``).

    The one home of the rule in Python (the compiled controller's port: kernel.c's sensors)."""
    return np.floor(np.asarray(value, dtype=float) / resolution + 0.5) * resolution


def quantize_floats(values, resolutions) -> list[float]:
    """:func:`quantize` of one Python float per channel with that channel's resolution, without
    numpy (the per-tick path): the same numbers."""
    try:
        return [math.floor(x / r + 0.5) * r for x, r in zip(values, resolutions)]
    except (ValueError, OverflowError):  # a NaN or infinite position (math.floor refuses it, numpy's passes it on)
        return quantize(np.array(values), np.array(resolutions)).tolist()


class DerivativeFilter:
    """Bilinear discretization of H(s) = w_c s / (s + w_c) acting on a vector of positions.

    The state is kept as Python floats: the sensors feed it once per control tick with
    :meth:`update_floats` (no numpy call); :meth:`update` is the same arithmetic on arrays.

    Args:
        cutoff_hz: corner frequency f_c (Hz), w_c = 2 pi f_c: one for every channel, or a
            sequence of ``size``, one per channel.
        period_s: sample period T (s).
        size: number of channels filtered in parallel.

    ``a`` and ``b`` are the per-channel coefficients (lists of ``size`` floats).
    """

    def __init__(self, cutoff_hz, period_s: float, size: int):
        self.cutoff_hz = _per_channel(cutoff_hz, size)
        self.a, self.b = [], []
        for fc in self.cutoff_hz:
            wc = 2.0 * math.pi * fc
            self.a.append((2.0 - wc * period_s) / (2.0 + wc * period_s))
            self.b.append(2.0 * wc / (2.0 + wc * period_s))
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
        self._output = [
            a * v + b * (p - p1) for a, b, v, p, p1 in zip(self.a, self.b, self._output, position, self._previous_input)
        ]
        self._previous_input = list(position)
        return list(self._output)

    def frequency_response(self, frequency_hz: float, period_s: float, channel: int = 0) -> complex:
        """H(e^{j w T}) of ``channel``'s discrete filter, for tests and documentation."""
        a, b = self.a[channel], self.b[channel]
        z = complex(math.cos(2 * math.pi * frequency_hz * period_s), math.sin(2 * math.pi * frequency_hz * period_s))
        return b * (z - 1.0) / (z - a)


class SecondOrderDerivativeFilter:
    """Bilinear discretization of H(s) = w_c^2 s / (s^2 + 2 zeta w_c s + w_c^2) on a vector of
    positions (coefficients in the module docstring); state in Python floats, like
    :class:`DerivativeFilter`.

    Args:
        cutoff_hz: natural frequency f_c (Hz), w_c = 2 pi f_c: one for every channel, or a
            sequence of ``size``, one per channel.
        damping: zeta (dimensionless).
        period_s: sample period T (s).
        size: number of channels filtered in parallel.

    ``b0``, ``a1`` and ``a2`` are the per-channel coefficients (lists of ``size`` floats).
    """

    def __init__(self, cutoff_hz, damping: float, period_s: float, size: int):
        self.cutoff_hz = _per_channel(cutoff_hz, size)
        k = 2.0 / period_s
        self.b0, self.a1, self.a2 = [], [], []
        for fc in self.cutoff_hz:
            wc = 2.0 * math.pi * fc
            D = k * k + 2.0 * damping * wc * k + wc * wc
            self.b0.append(wc * wc * k / D)
            self.a1.append(2.0 * (wc * wc - k * k) / D)
            self.a2.append((k * k - 2.0 * damping * wc * k + wc * wc) / D)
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
        output = [
            b0 * (p - p2) - a1 * v1 - a2 * v2
            for b0, a1, a2, p, p2, v1, v2 in zip(self.b0, self.a1, self.a2, position, self._p2, self._v1, self._v2)
        ]
        self._p2, self._p1 = self._p1, list(position)
        self._v2, self._v1 = self._v1, output
        return list(output)

    def frequency_response(self, frequency_hz: float, period_s: float, channel: int = 0) -> complex:
        """H(e^{j w T}) of ``channel``'s discrete filter, for tests and documentation."""
        b0, a1, a2 = self.b0[channel], self.a1[channel], self.a2[channel]
        w = 2 * math.pi * frequency_hz * period_s
        zi = complex(math.cos(w), -math.sin(w))  # z^-1
        return b0 * (1.0 - zi * zi) / (1.0 + a1 * zi + a2 * zi * zi)


def _float_list(values) -> list[float]:
    """A vector of positions as a list of Python floats (the filters' state)."""
    return np.asarray(values, dtype=float).reshape(-1).tolist()


def _per_channel(cutoff_hz, size: int) -> list[float]:
    """``cutoff_hz`` (one number, or one per channel) as a list of ``size`` floats."""
    if isinstance(cutoff_hz, (int, float, np.integer, np.floating)):
        return [float(cutoff_hz)] * size
    cutoffs = [float(fc) for fc in cutoff_hz]
    if len(cutoffs) != size:
        raise ValueError(f"{len(cutoffs)} cutoffs for {size} channels")
    return cutoffs


def channel_cutoffs_hz(config: SensorParts, channels) -> list[float]:
    """Each channel's filter cutoff f_c (Hz).

    ``channels``: the channels' kinds in order, each ``"cart"`` (a cart position) or
    ``"pendulum"`` (a pendulum angle).
    """
    return [config.cutoff_hz(kind) for kind in channels]


def velocity_filter(config: SensorParts, period_s: float, channels):
    """The sensors' velocity filter: first or second order, one cutoff per channel.

    ``channels``: the channels' kinds in order (``"cart"`` or ``"pendulum"``, see
    :func:`channel_cutoffs_hz`). A bare count is accepted only when the cart and pendulum
    cutoffs are the same (it cannot tell the channels apart).
    """
    if isinstance(channels, (int, np.integer)):
        common = {config.cart_cutoff_hz, config.pendulum_cutoff_hz}
        if len(common) != 1:
            raise ValueError(
                "the cart and pendulum velocity-filter cutoffs differ: pass the channels' kinds "
                "('cart' / 'pendulum'), not a count"
            )
        cutoffs = [common.pop()] * int(channels)
    else:
        cutoffs = channel_cutoffs_hz(config, channels)
    if config.velocity_filter_order == 2:
        return SecondOrderDerivativeFilter(cutoffs, config.velocity_filter_damping, period_s, len(cutoffs))
    return DerivativeFilter(cutoffs, period_s, len(cutoffs))


class CartSensors:
    """All carts' encoders and velocity filters, read once per control tick.

    ``measure`` returns, per cart, the state vector the controller sees in the design
    model's order: [x, theta, xdot, thetadot] for a pendulum cart, [x, xdot] for a bare cart.

    A tick's arithmetic is done on Python floats (a handful of channels: cheaper than numpy's
    per-call cost), with the same IEEE operations in the same order as the array formulas
    (:func:`quantize`, the filters' ``update``), so the readings are the same bit for bit.

    Args:
        carts: the plant's :class:`~mjbench.platform.builder.CartIndex` entries.
        config: the sensors' :class:`~mjbench.platform.parts.SensorParts`
            (:func:`mjbench.scenario.parts.sensor_parts` of a scenario).
        period_s: the control period (s), the filters' sample time.
    """

    def __init__(self, carts, config: SensorParts, period_s: float):
        self.ideal = config.ideal
        position_qpos, velocity_dofs, resolutions, kinds, slices = [], [], [], [], []
        for cart in carts:
            start = len(position_qpos)
            position_qpos.append(cart.slide_qpos)
            velocity_dofs.append(cart.slide_dof)
            resolutions.append(config.cart_encoder_m_per_count)
            kinds.append("cart")
            if cart.has_pendulum:
                position_qpos.append(cart.hinge_qpos)
                velocity_dofs.append(cart.hinge_dof)
                resolutions.append(config.pendulum_encoder_rad_per_count)
                kinds.append("pendulum")
            slices.append(slice(start, len(position_qpos)))
        self.position_qpos = np.array(position_qpos)
        self.velocity_dofs = np.array(velocity_dofs)
        self.resolutions = np.array(resolutions)
        self.slices = slices
        self.channel_kinds = tuple(kinds)  # "cart" or "pendulum", per channel
        self.filter = velocity_filter(config, period_s, kinds)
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
        return exact.copy() if self.ideal else quantize(exact, self.resolutions)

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
        return quantize_floats(exact, self._resolution_floats)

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
