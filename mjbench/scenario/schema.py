"""The scenario schema: frozen pydantic models with unknown keys forbidden.

Every physical quantity carries its unit in its name. A scenario describes the
platform (carts, pendulums, track), the unmodeled uncertainty of the true plant
(friction, cable; per cart), the sensors and the timesteps. ``Scenario.nominal()``
returns the same scenario with every unmodeled effect switched off: the plant of
thesis eq. 2.22-2.24.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

from pydantic import Field, field_validator, model_validator

from mjbench.platform import parameters as P

from mjbench.scenario.control_schema import (
    AdaptationConfig,
    AnalysisConfig,
    ControllerConfig,
    DesignCheckConfig,
    GraphConfig,
    LeaderConfig,
    OutputConfig,
)
from mjbench.scenario.adverse_schema import Fault, SafetyConfig
from mjbench.scenario.schema_base import FiniteFloat, NonNegativeFloat, PositiveFloat, Strict


class MotorConfig(Strict):
    """DC motor and transmission (Table 2.3). Same for every cart unless a cart overrides it."""

    gear_ratio: PositiveFloat = P.MotorParameters.gear_ratio
    gearbox_efficiency: Annotated[float, Field(gt=0.0, le=1.0)] = P.MotorParameters.gearbox_efficiency
    motor_efficiency: Annotated[float, Field(gt=0.0, le=1.0)] = P.MotorParameters.motor_efficiency
    torque_constant_nm_per_a: PositiveFloat = P.MotorParameters.torque_constant_nm_per_a
    back_emf_constant_v_s_per_rad: PositiveFloat = P.MotorParameters.back_emf_constant_v_s_per_rad
    resistance_ohm: PositiveFloat = P.MotorParameters.resistance_ohm
    pinion_radius_m: Annotated[float, Field(gt=0.0, le=0.1)] = P.MotorParameters.pinion_radius_m
    rotor_inertia_kg_m2: NonNegativeFloat = P.MotorParameters.rotor_inertia_kg_m2
    voltage_limit_v: Annotated[float, Field(gt=0.0, le=1000.0)] = P.MotorParameters.voltage_limit_v

    def parameters(self) -> P.MotorParameters:
        return P.MotorParameters(**self.model_dump())


class PendulumConfig(Strict):
    """A custom pendulum (uniform rod). The named ones are ``long`` and ``medium`` (Table 2.3)."""

    mass_kg: Annotated[float, Field(gt=0.0, le=100.0)]
    length_m: Annotated[float, Field(gt=0.0, le=5.0)]
    inertia_about_com_kg_m2: PositiveFloat
    pivot_damping_n_m_s_per_rad: NonNegativeFloat = 0.0024


class FrictionConfig(Strict):
    """Cart-side Coulomb + stick-slip friction, simulated with dcmotor's LuGre model.

    Steady sliding at speed v gives the Stribeck curve
    F(v) = sign(v) [F_c + (F_s - F_c) exp(-(v / v_s)^2)] (the viscous part is B_eq).
    ``bristle_damping_n_s_per_m`` None means critical damping for 1 kg, 2 sqrt(sigma_0 * 1 kg).
    """

    coulomb_n: NonNegativeFloat = 1.0
    static_n: NonNegativeFloat = 1.4
    stribeck_velocity_m_s: Annotated[float, Field(gt=0.0, le=10.0)] = 0.01
    bristle_stiffness_n_per_m: Annotated[float, Field(gt=0.0, le=1e8)] = 1e5
    bristle_damping_n_s_per_m: NonNegativeFloat | None = None

    @model_validator(mode="after")
    def _static_not_below_coulomb(self) -> "FrictionConfig":
        if self.static_n < self.coulomb_n:
            raise ValueError(
                f"static_n ({self.static_n}) must be >= coulomb_n ({self.coulomb_n}): "
                "static friction is the breakaway force, at least the kinetic one"
            )
        return self

    @property
    def bristle_damping(self) -> float:
        if self.bristle_damping_n_s_per_m is not None:
            return self.bristle_damping_n_s_per_m
        return 2.0 * math.sqrt(self.bristle_stiffness_n_per_m * 1.0)

    @property
    def enabled(self) -> bool:
        return self.static_n > 0.0 or self.coulomb_n > 0.0


class CableConfig(Strict):
    """The umbilical cable: restoring spring to a neutral point plus viscous and dry drag.

    Force on the cart: F = -k (x - x_n) - b xdot - (dry friction up to ``dry_friction_n``),
    with x the cart position on the track and x_n = ``neutral_position_m`` (track coordinates).
    """

    stiffness_n_per_m: NonNegativeFloat = 0.5
    damping_n_s_per_m: NonNegativeFloat = 0.2
    dry_friction_n: NonNegativeFloat = 0.1
    neutral_position_m: Annotated[float, Field(ge=-5.0, le=5.0)] = 0.0

    @property
    def enabled(self) -> bool:
        return self.stiffness_n_per_m > 0 or self.damping_n_s_per_m > 0 or self.dry_friction_n > 0


class CartUncertainty(Strict):
    """Per-cart override of the uncertainty defaults (heterogeneous carts)."""

    friction: FrictionConfig | None = None
    cable: CableConfig | None = None


class UncertaintyConfig(Strict):
    """Unmodeled effects of the true plant. ``enabled: false`` leaves the nominal plant."""

    enabled: bool = True
    friction: FrictionConfig = FrictionConfig()
    cable: CableConfig = CableConfig()
    carts: dict[str, CartUncertainty] = {}

    def friction_for(self, cart: str) -> FrictionConfig | None:
        if not self.enabled:
            return None
        override = self.carts.get(cart)
        chosen = override.friction if override and override.friction is not None else self.friction
        return chosen if chosen.enabled else None

    def cable_for(self, cart: str) -> CableConfig | None:
        if not self.enabled:
            return None
        override = self.carts.get(cart)
        chosen = override.cable if override and override.cable is not None else self.cable
        return chosen if chosen.enabled else None


class CartConfig(Strict):
    """One cart on the track, with its pendulum (``long``, ``medium``, a custom one, or ``none``)."""

    name: Annotated[str, Field(pattern=r"^[A-Za-z][A-Za-z0-9_]{0,31}$")]
    position_m: FiniteFloat
    pendulum: Literal["long", "medium", "none"] | PendulumConfig = "none"
    mass_kg: Annotated[float, Field(gt=0.0, le=100.0)] = P.CartParameters.mass_kg
    viscous_damping_n_s_per_m: NonNegativeFloat = P.CartParameters.viscous_damping_n_s_per_m
    length_m: Annotated[float, Field(gt=0.0, le=1.0)] = P.CartParameters.length_m
    initial_angle_rad: Annotated[float, Field(ge=-math.pi, le=math.pi)] = 0.0

    @field_validator("name")
    @classmethod
    def _not_reserved(cls, value):
        if value == "leader":
            raise ValueError("'leader' is reserved for the leader (as a link sender in faults); name the cart otherwise")
        return value

    @field_validator("pendulum", mode="before")
    @classmethod
    def _known_pendulum(cls, value):
        if isinstance(value, str) and value not in ("long", "medium", "none"):
            raise ValueError(
                f"unknown pendulum {value!r}: use 'long', 'medium', 'none', or a mapping with "
                "mass_kg, length_m, inertia_about_com_kg_m2"
            )
        return value

    def cart_parameters(self) -> P.CartParameters:
        return P.CartParameters(
            mass_kg=self.mass_kg, viscous_damping_n_s_per_m=self.viscous_damping_n_s_per_m, length_m=self.length_m
        )

    def pendulum_parameters(self) -> P.PendulumParameters | None:
        if self.pendulum == "none":
            return None
        if isinstance(self.pendulum, str):
            return P.PENDULUMS[self.pendulum]
        return P.PendulumParameters(name=f"{self.name}_pendulum", **self.pendulum.model_dump())


def _default_carts() -> tuple[CartConfig, ...]:
    return (
        CartConfig(name="agent1", position_m=-0.30, pendulum="long"),
        CartConfig(name="agent2", position_m=0.0, pendulum="none"),
        CartConfig(name="agent3", position_m=0.30, pendulum="medium"),
    )


class PlatformConfig(Strict):
    """The track and the carts on it (thesis Sec. 2.5, Fig. 2.2)."""

    track_length_m: Annotated[float, Field(gt=0.0, le=100.0)] = P.TRACK_LENGTH_M
    motor: MotorConfig = MotorConfig()
    carts: tuple[CartConfig, ...] = Field(default_factory=_default_carts, min_length=1, max_length=256, strict=False)

    @model_validator(mode="after")
    def _carts_fit_on_track(self) -> "PlatformConfig":
        names = [c.name for c in self.carts]
        duplicates = sorted({n for n in names if names.count(n) > 1})
        if duplicates:
            raise ValueError(f"cart names must be unique, repeated: {duplicates}")
        half = 0.5 * self.track_length_m
        ordered = sorted(self.carts, key=lambda c: c.position_m)
        for cart in ordered:
            if abs(cart.position_m) + 0.5 * cart.length_m > half:
                raise ValueError(
                    f"cart {cart.name!r} at position_m={cart.position_m} does not fit between the end stops "
                    f"at +/-{half} m (cart length {cart.length_m} m)"
                )
        for left, right in zip(ordered, ordered[1:]):
            gap = right.position_m - left.position_m - 0.5 * (left.length_m + right.length_m)
            if gap < 0.0:
                raise ValueError(
                    f"carts {left.name!r} and {right.name!r} overlap (positions {left.position_m} and "
                    f"{right.position_m} m, lengths {left.length_m} and {right.length_m} m): space them further apart"
                )
        return self


class SensorConfig(Strict):
    """Encoders and velocity estimation as on the hardware (docs/platform.md, Sensors).

    ``ideal: true`` (as in the nominal plant) passes exact positions and velocities.
    Velocities are otherwise estimated from the quantized positions by a derivative filter
    (mjbench/platform/sensors.py). The default is the filter of Quanser's IP02 set-up scripts
    (SETUP_IP02_SIP and siblings), the "derivative filters provided by the manufacturer" of
    thesis Sec. 2.5: second order, H(s) = w_c^2 s / (s^2 + 2 zeta w_c s + w_c^2) with
    w_c = 2 pi 10 rad/s and zeta = 0.9. ``velocity_filter_order: 1`` selects the first-order
    H(s) = w_c s / (s + w_c) instead (this package's default before, at 50 Hz).

    A channel is one encoder: a cart position or a pendulum angle. Each channel's cutoff is
    ``cart_velocity_filter_cutoff_hz`` or ``pendulum_velocity_filter_cutoff_hz`` when set, and
    ``velocity_filter_cutoff_hz`` otherwise (one of Quanser's IP02 set-ups uses 2 pi 50 rad/s
    for the cart channel and 2 pi 10 rad/s for the pendulum channel).
    """

    ideal: bool = False
    cart_encoder_m_per_count: PositiveFloat = P.CART_ENCODER_M_PER_COUNT
    pendulum_encoder_rad_per_count: PositiveFloat = P.PENDULUM_ENCODER_RAD_PER_COUNT
    velocity_filter_cutoff_hz: Annotated[float, Field(gt=0.0, le=1e5)] = 10.0
    """f_c (Hz) of every channel's filter, w_c = 2 pi f_c: the natural frequency of the
    second-order filter, the corner of the first-order one. Default 10 Hz (w_c = 2 pi 10 rad/s,
    Quanser IP02 set-up scripts)."""
    velocity_filter_order: Literal[1, 2] = 2
    """1: H(s) = w_c s / (s + w_c); 2 (default, Quanser IP02 set-up): H(s) = w_c^2 s / (s^2 + 2 zeta w_c s + w_c^2)."""
    velocity_filter_damping: Annotated[float, Field(gt=0.0, le=10.0)] = 0.9
    """zeta (dimensionless) of the second-order filter; 0.9 as in Quanser's IP02 set-up scripts."""
    cart_velocity_filter_cutoff_hz: Annotated[float, Field(gt=0.0, le=1e5)] | None = None
    """f_c (Hz) of the cart-position channels' filter; None: ``velocity_filter_cutoff_hz``.
    One Quanser IP02 set-up uses 50 Hz (w_c = 2 pi 50 rad/s) here."""
    pendulum_velocity_filter_cutoff_hz: Annotated[float, Field(gt=0.0, le=1e5)] | None = None
    """f_c (Hz) of the pendulum-angle channels' filter; None: ``velocity_filter_cutoff_hz``.
    Quanser's IP02 set-ups use 10 Hz (w_c = 2 pi 10 rad/s) here."""

    def channel_cutoff_hz(self, channel: str) -> float:
        """The filter cutoff f_c (Hz) of a ``"cart"`` (position) or ``"pendulum"`` (angle) channel."""
        if channel == "cart":
            own = self.cart_velocity_filter_cutoff_hz
        elif channel == "pendulum":
            own = self.pendulum_velocity_filter_cutoff_hz
        else:
            raise ValueError(f"unknown sensor channel {channel!r}: 'cart' or 'pendulum'")
        return self.velocity_filter_cutoff_hz if own is None else own


class PhysicsConfig(Strict):
    """MuJoCo options. The control period must be a whole multiple of the physics timestep."""

    timestep_s: Annotated[float, Field(gt=0.0, le=0.01)] = 0.001
    integrator: Literal["implicitfast", "Euler", "implicit", "RK4"] = "implicitfast"
    gravity_m_s2: Annotated[float, Field(ge=0.0, le=100.0)] = P.GRAVITY_M_S2


class ControlTiming(Strict):
    """When the controller runs: every ``period_s`` seconds of simulation time."""

    period_s: Annotated[float, Field(gt=0.0, le=1.0)] = 0.001


class Scenario(Strict):
    """A complete mjbench scenario."""

    name: Annotated[str, Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")] = "scenario"
    description: str = ""
    duration: Annotated[float, Field(gt=0.0, le=1e6)] = 500.0
    seed: Annotated[int, Field(ge=0, le=2**63 - 1)] = 0
    physics: PhysicsConfig = PhysicsConfig()
    control: ControlTiming = ControlTiming()
    platform: PlatformConfig = PlatformConfig()
    uncertainty: UncertaintyConfig = UncertaintyConfig()
    sensors: SensorConfig = SensorConfig()
    graph: GraphConfig = GraphConfig()
    leader: LeaderConfig = LeaderConfig()
    controller: ControllerConfig = ControllerConfig()
    adaptation: AdaptationConfig = AdaptationConfig()
    analysis: AnalysisConfig = AnalysisConfig()
    design: DesignCheckConfig = DesignCheckConfig()
    outputs: OutputConfig = OutputConfig()
    faults: tuple[Fault, ...] = Field(default=(), strict=False, max_length=1000)
    safety: SafetyConfig = SafetyConfig()

    @model_validator(mode="after")
    def _consistent(self) -> "Scenario":
        ratio = self.control.period_s / self.physics.timestep_s
        if abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio) or round(ratio) < 1:
            raise ValueError(
                f"control.period_s ({self.control.period_s}) must be a whole multiple of physics.timestep_s "
                f"({self.physics.timestep_s}); got ratio {ratio:.6g}"
            )
        names = {c.name for c in self.platform.carts}
        unknown = sorted(set(self.uncertainty.carts) - names)
        if unknown:
            raise ValueError(f"uncertainty.carts names unknown carts {unknown}; the carts are {sorted(names)}")
        graph_names = {n for edge in self.graph.edges for n in edge} | set(self.graph.leader_edges)
        unknown = sorted(graph_names - names)
        if unknown:
            raise ValueError(f"graph names unknown agents {unknown}; the carts are {sorted(names)}")
        self._check_faults(self._check_graph())
        self._check_safety_filter()
        unknown = sorted(set(self.controller.agents) - names)
        if unknown:
            raise ValueError(f"controller.agents names unknown carts {unknown}; the carts are {sorted(names)}")
        end = self.analysis.window_end_s if self.analysis.window_end_s is not None else self.duration
        if not self.analysis.window_start_s < end <= self.duration:
            raise ValueError(
                f"analysis window [{self.analysis.window_start_s}, {end}] s must be non-empty and inside "
                f"[0, duration={self.duration}] s; shorten it or lengthen duration"
            )
        if self.outputs.record_period_s < self.control.period_s:
            raise ValueError(
                f"outputs.record_period_s ({self.outputs.record_period_s}) must be >= control.period_s "
                f"({self.control.period_s})"
            )
        return self

    def _check_graph(self):
        """The scenario's graph (:func:`mjbench.control.graph.graph_of`), or a ValueError saying what is wrong."""
        from mjbench.control.graph import graph_of

        names = [c.name for c in self.platform.carts]
        if self.graph.preset == "ring" and len(names) < 2:
            raise ValueError("graph.preset ring needs at least 2 carts")
        try:
            return graph_of(names, self.graph)
        except ValueError as error:
            if self.graph.preset != "none":
                raise
            raise ValueError(f"graph: {error}") from None

    def _check_faults(self, graph) -> None:
        carts = {c.name: c for c in self.platform.carts}
        names = list(carts)
        for k, fault in enumerate(self.faults):
            where = f"faults.{k} ({fault.kind})"
            if hasattr(fault, "agent") and fault.agent not in carts:
                raise ValueError(f"{where}: unknown agent {fault.agent!r}; the carts are {names}")
            if getattr(fault, "channel", None) == "angle" and carts[fault.agent].pendulum == "none":
                raise ValueError(f"{where}: {fault.agent!r} has no pendulum, so no angle encoder; use channel: position")
            if hasattr(fault, "sender"):
                if fault.receiver not in carts:
                    raise ValueError(f"{where}: unknown receiver {fault.receiver!r}; the carts are {names}")
                if fault.sender == "leader":
                    if not graph.leader_gain(fault.receiver):
                        raise ValueError(f"{where}: {fault.receiver!r} does not receive the leader; no such link")
                elif fault.sender not in graph.in_neighbours(fault.receiver):
                    raise ValueError(
                        f"{where}: there is no link {fault.sender} -> {fault.receiver} in the graph; "
                        f"{fault.receiver!r} receives from {list(graph.in_neighbours(fault.receiver))}"
                        + (" and the leader" if graph.leader_gain(fault.receiver) else "")
                    )
            if fault.end_s is not None and fault.start_s >= self.duration:
                raise ValueError(f"{where}: starts at {fault.start_s} s, after the run ends ({self.duration} s)")

    def _check_safety_filter(self) -> None:
        """The filter's margins must leave every cart room on the track, and each cart must start
        inside the set the filter keeps (else it starts in violation and the first tick jerks)."""
        chosen = self.safety.filter
        if chosen.kind == "none":
            return
        half = 0.5 * self.platform.track_length_m
        for cart in self.platform.carts:
            low = -half + chosen.end_margin_m + 0.5 * cart.length_m
            if not low < cart.position_m < -low:
                raise ValueError(
                    f"safety.filter.end_margin_m ({chosen.end_margin_m} m) does not fit the track for {cart.name!r}: "
                    f"its {cart.length_m} m body at {cart.position_m} m must lie that far inside the end stops at "
                    f"+/-{half} m; lower end_margin_m"
                )
        self._check_braking(chosen.braking_m_s2)
        if chosen.spacing_m is None:
            return
        ordered = sorted(self.platform.carts, key=lambda c: c.position_m)
        for left, right in zip(ordered[:-1], ordered[1:]):
            gap = right.position_m - left.position_m - 0.5 * (left.length_m + right.length_m)
            if gap <= chosen.spacing_m:
                raise ValueError(
                    f"safety.filter.spacing_m ({chosen.spacing_m} m) does not fit the track: {left.name!r} and "
                    f"{right.name!r} start {gap:.4g} m apart; lower spacing_m or move the carts apart"
                )

    def _check_braking(self, braking_m_s2: float) -> None:
        """The filter plans to stop at a_b = ``braking_m_s2``: the voltage limit must give every cart
        more than that at rest, upright (b V on the nominal model), or the filter cannot keep its promise."""
        from mjbench.safety.model import CartAcceleration

        motor = P.MotorParameters(**self.platform.motor.model_dump())
        limit = motor.voltage_limit_v
        for cart in self.platform.carts:
            pendulum = cart.pendulum_parameters()
            model = CartAcceleration(cart.cart_parameters(), motor, pendulum, self.physics.gravity_m_s2)
            at_rest = [0.0, 0.0, 0.0, 0.0] if pendulum is not None else [0.0, 0.0]
            most = model.coefficients(at_rest)[1] * limit
            if braking_m_s2 >= most:
                raise ValueError(
                    f"safety.filter.braking_m_s2 ({braking_m_s2} m/s^2) is more than the voltage limit can brake "
                    f"{cart.name!r} at ({most:.3g} m/s^2 at {limit} V); lower braking_m_s2"
                )

    @property
    def analysis_window_s(self) -> tuple[float, float]:
        """The metric window [t0, t1] (s)."""
        end = self.analysis.window_end_s if self.analysis.window_end_s is not None else self.duration
        return (self.analysis.window_start_s, end)

    @property
    def control_substeps(self) -> int:
        """Physics steps per control period (a whole number, checked at load)."""
        return int(round(self.control.period_s / self.physics.timestep_s))

    @property
    def record_every(self) -> int:
        """Control ticks between recorded instants (``outputs.record_period_s`` in control periods, at least 1)."""
        return max(1, int(round(self.outputs.record_period_s / self.control.period_s)))

    def nominal(self) -> "Scenario":
        """The same scenario with every unmodeled effect off: the plant of eq. 2.22-2.24."""
        return self.model_copy(
            update={
                "uncertainty": self.uncertainty.model_copy(update={"enabled": False}),
                "sensors": self.sensors.model_copy(update={"ideal": True}),
            }
        )
