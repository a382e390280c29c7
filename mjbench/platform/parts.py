"""The plain parts the platform layer builds from: the plant's and the sensors'.

A :class:`~mjbench.scenario.schema.Scenario` is resolved into these once, at the top of a
run (:func:`mjbench.scenario.parts.resolve`); the builder, the sensors and the summary
take them and never call back up into the schema. Every field is a number, a string or
one of :mod:`mjbench.platform.parameters`' dataclasses, with its unit in its name; defaults
that depend on other settings (the LuGre bristle damping, a channel's filter cutoff) are
already resolved.
"""

from __future__ import annotations

from dataclasses import dataclass

from mjbench.platform.parameters import CartParameters, MotorParameters, PendulumParameters


@dataclass(frozen=True)
class FrictionParts:
    """Cart-side LuGre friction (Coulomb + stick-slip), every value resolved.

    Steady sliding at speed v: F(v) = sign(v) [F_c + (F_s - F_c) exp(-(v / v_s)^2)].

    Attributes:
        coulomb_n: F_c (N); static_n: F_s (N); stribeck_velocity_m_s: v_s (m/s);
        bristle_stiffness_n_per_m: sigma_0 (N/m); bristle_damping_n_s_per_m: sigma_1 (N s/m).
    """

    coulomb_n: float
    static_n: float
    stribeck_velocity_m_s: float
    bristle_stiffness_n_per_m: float
    bristle_damping_n_s_per_m: float


@dataclass(frozen=True)
class CableParts:
    """The umbilical cable: F = -k (x - x_n) - b xdot - dry drag up to ``dry_friction_n``.

    Attributes:
        stiffness_n_per_m: k (N/m); damping_n_s_per_m: b (N s/m); dry_friction_n: F_d (N);
        neutral_position_m: x_n, in track coordinates (m).
    """

    stiffness_n_per_m: float
    damping_n_s_per_m: float
    dry_friction_n: float
    neutral_position_m: float


@dataclass(frozen=True)
class CartParts:
    """One cart on the track, with its pendulum and its share of the unmodeled uncertainty.

    Attributes:
        name: the cart's (agent's) name.
        position_m: where it starts on the track (m, track coordinates).
        cart: mass, viscous damping B_eq, length.
        pendulum: the pendulum's parameters, or None for a bare cart.
        pendulum_kind: ``"long"``, ``"medium"``, ``"custom"`` or ``"none"`` (Table 2.4 is by kind).
        initial_angle_rad: the pendulum's initial angle (rad; 0 without a pendulum).
        friction: the cart's friction, or None (off, or the nominal plant).
        cable: the cart's cable, or None (off, or the nominal plant).
    """

    name: str
    position_m: float
    cart: CartParameters
    pendulum: PendulumParameters | None
    pendulum_kind: str
    initial_angle_rad: float
    friction: FrictionParts | None
    cable: CableParts | None


@dataclass(frozen=True)
class PlantParts:
    """Everything the true plant (:func:`mjbench.platform.builder.build_plant`) is built from.

    Attributes:
        name: the scenario's name (the model is ``mjbench_<name>``).
        track_length_m: between the end stops (m).
        motor: the DC motor and transmission (Table 2.3), the same for every cart.
        carts: one :class:`CartParts` per cart, in scenario order.
        timestep_s: MuJoCo's timestep (s); integrator: MuJoCo's integrator by name;
        gravity_m_s2: g (m/s^2).
        uncertain: False for the nominal plant (no friction, no cable).
    """

    name: str
    track_length_m: float
    motor: MotorParameters
    carts: tuple[CartParts, ...]
    timestep_s: float
    integrator: str
    gravity_m_s2: float
    uncertain: bool

    def cart(self, name: str) -> CartParts:
        for cart in self.carts:
            if cart.name == name:
                return cart
        raise KeyError(f"no cart named {name!r}; carts are {[c.name for c in self.carts]}")


@dataclass(frozen=True)
class SensorParts:
    """The encoders and velocity filters (docs/platform.md, Sensors), cutoffs resolved per channel.

    Attributes:
        ideal: exact positions and velocities (the nominal plant's sensors).
        cart_encoder_m_per_count, pendulum_encoder_rad_per_count: quantization steps.
        velocity_filter_order: 1 (w_c s / (s + w_c)) or 2 (w_c^2 s / (s^2 + 2 zeta w_c s + w_c^2)).
        velocity_filter_damping: zeta of the second-order filter.
        cart_cutoff_hz, pendulum_cutoff_hz: f_c (Hz, w_c = 2 pi f_c) of the cart-position and
            pendulum-angle channels.
    """

    ideal: bool
    cart_encoder_m_per_count: float
    pendulum_encoder_rad_per_count: float
    velocity_filter_order: int
    velocity_filter_damping: float
    cart_cutoff_hz: float
    pendulum_cutoff_hz: float

    def cutoff_hz(self, channel: str) -> float:
        """f_c (Hz) of a ``"cart"`` (position) or ``"pendulum"`` (angle) channel."""
        if channel == "cart":
            return self.cart_cutoff_hz
        if channel == "pendulum":
            return self.pendulum_cutoff_hz
        raise ValueError(f"unknown sensor channel {channel!r}: 'cart' or 'pendulum'")


__all__ = ["CableParts", "CartParts", "FrictionParts", "PlantParts", "SensorParts"]
