"""A scenario resolved once into the plain parts each lower layer takes.

The platform and control layers sit below the schema (docs/architecture.md) and take no
:class:`~mjbench.scenario.schema.Scenario`: the plant builder and the sensors take
:class:`~mjbench.platform.parts.PlantParts` and :class:`~mjbench.platform.parts.SensorParts`,
the controller design :class:`~mjbench.control.parts.GainSettings` and the
:class:`~mjbench.control.graph.CommunicationGraph`. :func:`resolve` makes all of them at the
top of a run (:func:`mjbench.stepping.core.prepare_run`); the functions below make one each.
"""

from __future__ import annotations

from dataclasses import dataclass

from mjbench.control.graph import CommunicationGraph, graph_of
from mjbench.control.parts import GainOverride, GainSettings
from mjbench.errors import MjbenchInputError
from mjbench.platform import parameters as P
from mjbench.platform.parts import CableParts, CartParts, FrictionParts, PlantParts, SensorParts
from mjbench.safety.parts import FilterParts, RangeSensorParts
from mjbench.scenario.adverse_schema import SafetyFilterConfig
from mjbench.scenario.schema import CableConfig, CartConfig, FrictionConfig, Scenario, SensorConfig


@dataclass(frozen=True)
class ScenarioParts:
    """Everything below the schema that a run of one scenario is built from.

    Attributes:
        plant: the true plant's parts; sensors: the encoders' and filters'; graph: the
        communication graph over the carts in order; gains: how the agents' gains are chosen;
        control_period_s: T (s), the control period.
    """

    plant: PlantParts
    sensors: SensorParts
    graph: CommunicationGraph
    gains: GainSettings
    control_period_s: float
    safety_filter: FilterParts | None = None


def resolve(scenario: Scenario) -> ScenarioParts:
    """The scenario's plain parts (every default that depends on other settings resolved)."""
    return ScenarioParts(
        plant=plant_parts(scenario),
        sensors=sensor_parts(scenario.sensors),
        graph=communication_graph(scenario),
        gains=gain_settings(scenario),
        control_period_s=float(scenario.control.period_s),
        safety_filter=filter_parts(scenario.safety.filter),
    )


def plant_parts(scenario: Scenario) -> PlantParts:
    """The true plant's parts: track, motor (Table 2.3), carts with their pendulums, and each
    cart's friction and cable (None where off, and for every cart when ``uncertainty.enabled``
    is false: the nominal plant of eq. 2.22-2.24)."""
    uncertainty = scenario.uncertainty
    return PlantParts(
        name=scenario.name,
        track_length_m=float(scenario.platform.track_length_m),
        motor=P.MotorParameters(**scenario.platform.motor.model_dump()),
        carts=tuple(
            _cart_parts(cart, uncertainty.friction_for(cart.name), uncertainty.cable_for(cart.name))
            for cart in scenario.platform.carts
        ),
        timestep_s=float(scenario.physics.timestep_s),
        integrator=scenario.physics.integrator,
        gravity_m_s2=float(scenario.physics.gravity_m_s2),
        uncertain=bool(uncertainty.enabled),
    )


def _cart_parts(cart: CartConfig, friction: FrictionConfig | None, cable: CableConfig | None) -> CartParts:
    pendulum = cart.pendulum_parameters()
    return CartParts(
        name=cart.name,
        position_m=float(cart.position_m),
        cart=cart.cart_parameters(),
        pendulum=pendulum,
        pendulum_kind=cart.pendulum if isinstance(cart.pendulum, str) else "custom",
        initial_angle_rad=float(cart.initial_angle_rad) if pendulum is not None else 0.0,
        friction=None if friction is None else FrictionParts(
            coulomb_n=friction.coulomb_n,
            static_n=friction.static_n,
            stribeck_velocity_m_s=friction.stribeck_velocity_m_s,
            bristle_stiffness_n_per_m=friction.bristle_stiffness_n_per_m,
            bristle_damping_n_s_per_m=friction.bristle_damping,
        ),
        cable=None if cable is None else CableParts(
            stiffness_n_per_m=cable.stiffness_n_per_m,
            damping_n_s_per_m=cable.damping_n_s_per_m,
            dry_friction_n=cable.dry_friction_n,
            neutral_position_m=cable.neutral_position_m,
        ),
    )


def filter_parts(config: SafetyFilterConfig) -> FilterParts | None:
    """The safety filter's parts (``safety.filter``), or None for ``kind: none``."""
    if config.kind == "none":
        return None
    sensor = config.range_sensor
    return FilterParts(
        end_margin_m=float(config.end_margin_m),
        spacing_m=None if config.spacing_m is None else float(config.spacing_m),
        class_k_gain_per_s=float(config.class_k_gain_per_s),
        braking_m_s2=float(config.braking_m_s2),
        velocity_cutoff_hz=float(config.velocity_cutoff_hz),
        range_sensor=None if sensor is None else RangeSensorParts(
            float(sensor.resolution_m), float(sensor.noise_std_m), float(sensor.rate_filter_cutoff_hz)
        ),
    )


def sensor_parts(config: SensorConfig) -> SensorParts:
    """The sensors' parts from a scenario's ``sensors`` section (each channel's cutoff resolved)."""
    return SensorParts(
        ideal=bool(config.ideal),
        cart_encoder_m_per_count=float(config.cart_encoder_m_per_count),
        pendulum_encoder_rad_per_count=float(config.pendulum_encoder_rad_per_count),
        velocity_filter_order=int(config.velocity_filter_order),
        velocity_filter_damping=float(config.velocity_filter_damping),
        cart_cutoff_hz=float(config.channel_cutoff_hz("cart")),
        pendulum_cutoff_hz=float(config.channel_cutoff_hz("pendulum")),
    )


def gain_settings(scenario: Scenario) -> GainSettings:
    """How the agents' gains are chosen (the scenario's ``controller`` gains and projection settings)."""
    config = scenario.controller
    return GainSettings(
        source=config.gains,
        overrides={
            name: GainOverride(tuple(g.K1), float(g.K2), tuple(g.gamma_w)) for name, g in config.agents.items()
        },
        lqr_state_weight=tuple(config.lqr_state_weight),
        lqr_integrator_weight=float(config.lqr_integrator_weight),
        lqr_input_weight=float(config.lqr_input_weight),
        default_gamma_w=float(config.default_gamma_w),
        w_max=float(config.w_max),
        projection_epsilon=float(config.projection_epsilon),
        lyapunov_q_scale=float(config.lyapunov_q_scale),
    )


def communication_graph(scenario: Scenario) -> CommunicationGraph:
    """The scenario's graph (``graph.preset`` or explicit edges), over the carts in order."""
    names = [c.name for c in scenario.platform.carts]
    try:
        return graph_of(names, scenario.graph)
    except ValueError as error:
        raise MjbenchInputError(f"graph: {error}") from None


__all__ = [
    "ScenarioParts",
    "communication_graph",
    "gain_settings",
    "plant_parts",
    "resolve",
    "sensor_parts",
]
