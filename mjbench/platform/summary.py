"""A human-readable summary of the plant a scenario builds (printed by ``mjbench model``)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from mjbench.platform.builder import Plant
from mjbench.platform.design_model import design_model

if TYPE_CHECKING:  # the scenario layer sits above this one (docs/architecture.md)
    from mjbench.scenario.schema import Scenario


def plant_summary(scenario: Scenario, plant: Plant) -> str:
    """Model sizes, timing, and per cart: pendulum, mass, friction, cable, design-model poles."""
    m = plant.model
    lines = [
        f"scenario {scenario.name!r}: {len(plant.carts)} carts on a {scenario.platform.track_length_m:.3f} m track"
        + (" (nominal plant: no friction, no cable, ideal sensors)" if not scenario.uncertainty.enabled else ""),
        f"  MuJoCo model: nq={m.nq} nv={m.nv} na={m.na} nu={m.nu} ntendon={m.ntendon}; "
        f"timestep {m.opt.timestep * 1e3:g} ms ({scenario.physics.integrator}), "
        f"control every {scenario.control.period_s * 1e3:g} ms ({scenario.control_substeps} substeps)",
        f"  sensors: {'ideal' if scenario.sensors.ideal else 'quantized encoders'}"
        + (
            ""
            if scenario.sensors.ideal
            else f" ({scenario.sensors.cart_encoder_m_per_count * 1e6:.4f} um, "
            f"{scenario.sensors.pendulum_encoder_rad_per_count:.3e} rad per count), "
            f"velocity filter {_velocity_filter_text(scenario.sensors)}"
        ),
    ]
    motor = scenario.platform.motor.parameters()
    for cart_config, index in zip(scenario.platform.carts, plant.carts):
        pendulum = cart_config.pendulum_parameters()
        model = design_model(cart_config.cart_parameters(), motor, pendulum, scenario.physics.gravity_m_s2)
        poles = np.linalg.eigvals(model.A)
        friction = scenario.uncertainty.friction_for(cart_config.name)
        cable = scenario.uncertainty.cable_for(cart_config.name)
        lines.append(
            f"  {cart_config.name}: start {cart_config.position_m:+.3f} m, cart {cart_config.mass_kg:g} kg, "
            + (f"pendulum {pendulum.name} ({pendulum.mass_kg:g} kg, L {pendulum.length_m:g} m)" if pendulum else "no pendulum")
        )
        lines.append(
            "    friction: "
            + (
                f"Coulomb {friction.coulomb_n:g} N, static {friction.static_n:g} N, "
                f"Stribeck {friction.stribeck_velocity_m_s:g} m/s (LuGre, sigma0 {friction.bristle_stiffness_n_per_m:g} N/m)"
                if friction
                else "none"
            )
            + "; cable: "
            + (
                f"k {cable.stiffness_n_per_m:g} N/m to {cable.neutral_position_m:+g} m, b {cable.damping_n_s_per_m:g} N s/m, "
                f"dry {cable.dry_friction_n:g} N"
                if cable
                else "none"
            )
        )
        lines.append("    design-model poles (1/s): " + ", ".join(_format_pole(p) for p in sorted(poles, key=lambda v: v.real)))
    return "\n".join(lines)


def _format_pole(value: complex) -> str:
    if abs(value.imag) < 1e-9:
        return f"{value.real:.4g}"
    return f"{value.real:.4g}{value.imag:+.4g}j"


def _velocity_filter_text(sensors) -> str:
    """E.g. "2nd order 10 Hz, zeta 0.9" or "1st order cart 50 Hz / pendulum 10 Hz"."""
    cart, pendulum = sensors.channel_cutoff_hz("cart"), sensors.channel_cutoff_hz("pendulum")
    cutoffs = f"{cart:g} Hz" if cart == pendulum else f"cart {cart:g} Hz / pendulum {pendulum:g} Hz"
    if sensors.velocity_filter_order == 2:
        return f"2nd order {cutoffs}, zeta {sensors.velocity_filter_damping:g}"
    return f"1st order {cutoffs}"
