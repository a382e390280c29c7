"""A human-readable summary of the plant a scenario builds (printed by ``mjbench model``)."""

from __future__ import annotations

import numpy as np

from mjbench.platform.builder import Plant
from mjbench.platform.design_model import design_model
from mjbench.platform.parts import PlantParts, SensorParts


def plant_summary(parts: PlantParts, sensors: SensorParts, control_period_s: float, plant: Plant) -> str:
    """Model sizes, timing, and per cart: pendulum, mass, friction, cable, design-model poles.

    ``parts``/``sensors``: what ``plant`` was built from; ``control_period_s``: T (s)."""
    m = plant.model
    substeps = int(round(control_period_s / parts.timestep_s))
    lines = [
        f"scenario {parts.name!r}: {len(plant.carts)} carts on a {parts.track_length_m:.3f} m track"
        + (" (nominal plant: no friction, no cable, ideal sensors)" if not parts.uncertain else ""),
        f"  MuJoCo model: nq={m.nq} nv={m.nv} na={m.na} nu={m.nu} ntendon={m.ntendon}; "
        f"timestep {m.opt.timestep * 1e3:g} ms ({parts.integrator}), "
        f"control every {control_period_s * 1e3:g} ms ({substeps} substeps)",
        f"  sensors: {'ideal' if sensors.ideal else 'quantized encoders'}"
        + (
            ""
            if sensors.ideal
            else f" ({sensors.cart_encoder_m_per_count * 1e6:.4f} um, "
            f"{sensors.pendulum_encoder_rad_per_count:.3e} rad per count), "
            f"velocity filter {_velocity_filter_text(sensors)}"
        ),
    ]
    for cart, index in zip(parts.carts, plant.carts):
        pendulum = cart.pendulum
        model = design_model(cart.cart, parts.motor, pendulum, parts.gravity_m_s2)
        poles = np.linalg.eigvals(model.A)
        friction, cable = cart.friction, cart.cable
        lines.append(
            f"  {cart.name}: start {cart.position_m:+.3f} m, cart {cart.cart.mass_kg:g} kg, "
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


def _velocity_filter_text(sensors: SensorParts) -> str:
    """E.g. "2nd order 10 Hz, zeta 0.9" or "1st order cart 50 Hz / pendulum 10 Hz"."""
    cart, pendulum = sensors.cart_cutoff_hz, sensors.pendulum_cutoff_hz
    cutoffs = f"{cart:g} Hz" if cart == pendulum else f"cart {cart:g} Hz / pendulum {pendulum:g} Hz"
    if sensors.velocity_filter_order == 2:
        return f"2nd order {cutoffs}, zeta {sensors.velocity_filter_damping:g}"
    return f"1st order {cutoffs}"
