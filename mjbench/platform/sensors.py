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

import numpy as np


def quantize(value: np.ndarray | float, resolution: float) -> np.ndarray:
    """The encoder reading: nearest whole count of ``resolution`` (same unit as ``value``)."""
    return np.floor(np.asarray(value, dtype=float) / resolution + 0.5) * resolution


class DerivativeFilter:
    """Bilinear discretization of H(s) = w_c s / (s + w_c) acting on a vector of positions.

    Args:
        cutoff_hz: corner frequency f_c (Hz), w_c = 2 pi f_c.
        period_s: sample period T (s).
        size: number of channels filtered in parallel.
    """

    def __init__(self, cutoff_hz: float, period_s: float, size: int):
        wc = 2.0 * math.pi * cutoff_hz
        self.a = (2.0 - wc * period_s) / (2.0 + wc * period_s)
        self.b = 2.0 * wc / (2.0 + wc * period_s)
        self._previous_input = np.zeros(size)
        self._output = np.zeros(size)

    def reset(self, initial_input: np.ndarray) -> None:
        """Start at rest on ``initial_input`` (no derivative kick at the first sample)."""
        self._previous_input = np.array(initial_input, dtype=float)
        self._output = np.zeros_like(self._previous_input)

    def update(self, position: np.ndarray) -> np.ndarray:
        """Feed one sample; return the velocity estimate (unit of ``position`` per second)."""
        position = np.asarray(position, dtype=float)
        self._output = self.a * self._output + self.b * (position - self._previous_input)
        self._previous_input = position.copy()
        return self._output.copy()

    def frequency_response(self, frequency_hz: float, period_s: float) -> complex:
        """H(e^{j w T}) of the discrete filter, for tests and documentation."""
        z = complex(math.cos(2 * math.pi * frequency_hz * period_s), math.sin(2 * math.pi * frequency_hz * period_s))
        return self.b * (z - 1.0) / (z - self.a)


class SecondOrderDerivativeFilter:
    """Bilinear discretization of H(s) = w_c^2 s / (s^2 + 2 zeta w_c s + w_c^2) on a vector of
    positions (coefficients in the module docstring).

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
        self._p1 = np.zeros(size)
        self._p2 = np.zeros(size)
        self._v1 = np.zeros(size)
        self._v2 = np.zeros(size)

    def reset(self, initial_input: np.ndarray) -> None:
        """Start at rest on ``initial_input`` (no derivative kick at the first samples)."""
        self._p1 = np.array(initial_input, dtype=float)
        self._p2 = self._p1.copy()
        self._v1 = np.zeros_like(self._p1)
        self._v2 = np.zeros_like(self._p1)

    def update(self, position: np.ndarray) -> np.ndarray:
        """Feed one sample; return the velocity estimate (unit of ``position`` per second)."""
        position = np.asarray(position, dtype=float)
        output = self.b0 * (position - self._p2) - self.a1 * self._v1 - self.a2 * self._v2
        self._p2, self._p1 = self._p1, position.copy()
        self._v2, self._v1 = self._v1, output
        return output.copy()

    def frequency_response(self, frequency_hz: float, period_s: float) -> complex:
        """H(e^{j w T}) of the discrete filter, for tests and documentation."""
        w = 2 * math.pi * frequency_hz * period_s
        zi = complex(math.cos(w), -math.sin(w))  # z^-1
        return self.b0 * (1.0 - zi * zi) / (1.0 + self.a1 * zi + self.a2 * zi * zi)


def velocity_filter(config, period_s: float, size: int):
    """The scenario's velocity filter (``SensorConfig``): first or second order."""
    if config.velocity_filter_order == 2:
        return SecondOrderDerivativeFilter(config.velocity_filter_cutoff_hz, config.velocity_filter_damping, period_s, size)
    return DerivativeFilter(config.velocity_filter_cutoff_hz, period_s, size)


class CartSensors:
    """All carts' encoders and velocity filters, read once per control tick.

    ``measure`` returns, per cart, the state vector the controller sees in the design
    model's order: [x, theta, xdot, thetadot] for a pendulum cart, [x, xdot] for a bare cart.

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

    def measure(self, data, corrupt=None) -> list[np.ndarray]:
        """One reading per cart (see class docstring); advances the velocity filters once.

        ``corrupt(readings) -> readings`` (optional) changes the encoder readings before the
        velocity filter, e.g. sensor faults.
        """
        positions = self._positions(data)
        if corrupt is not None:
            positions = corrupt(positions)
        if self.ideal:
            velocities = data.qvel[self.velocity_dofs].copy()
        else:
            velocities = self.filter.update(positions)
        return [np.concatenate((positions[s], velocities[s])) for s in self.slices]
