"""The identification experiment: a setpoint profile for a position loop, and its simulation.

A lab runs the profile on its carts with a position loop (Quanser's IP02 position-control lab,
a PD on the encoder), logs the applied voltages and the encoders, and gives the log to
``mjbench calibrate``. The pendulums hang down (or are removed) during the experiment.

The profile moves every cart by the same displacement, so the carts keep their spacing and
use all the track there is: the range is +/- ``amplitude`` = 90 % of the smallest room any cart
has to the stops (cart half-length and 2 cm margin taken off). It has, in order
(docs/calibration.md says which parameter each part reveals):

1. slow triangles at speeds from 2 to 20 mm/s (around the Stribeck speed): the Stribeck curve;
2. faster triangles, 50 to 400 mm/s: Coulomb friction and viscous damping (force rising with speed);
3. a staircase over the range with 1.5 s dwells, both ways: the cable spring (force rising
   with position) and a breakaway at every step;
4. small steps of 1 and 3 mm, both ways: static friction (whether and when the cart breaks away).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mjbench.calibrate.measured import CartLog, MeasuredLog

MARGIN_M = 0.02
SLOW_SPEEDS_M_S = (0.002, 0.005, 0.01, 0.02)
FAST_SPEEDS_M_S = (0.05, 0.1, 0.2, 0.4)
SLOW_LEG_S = 2.0  # each slow triangle leg lasts this long (amplitude = speed x leg)
DWELL_S = 1.5
POSITION_GAIN_V_PER_M = 150.0  # the position loop used to simulate the experiment
VELOCITY_GAIN_V_S_PER_M = 2.0


@dataclass(frozen=True)
class Profile:
    """A setpoint profile: times (N,) s and one setpoint (N,) per cart (m, displacement from its start)."""

    time_s: np.ndarray
    setpoint_m: dict[str, np.ndarray]

    def to_csv(self, path) -> None:
        from mjbench.io.atomic import write_text_atomic

        names = ["time_s"] + [f"{name}.setpoint_m" for name in self.setpoint_m]
        table = np.column_stack([self.time_s, *self.setpoint_m.values()])
        write_text_atomic(path, "\n".join([",".join(names)] + [",".join(f"{v:.6f}" for v in row) for row in table]) + "\n")


def common_amplitude_m(scenario) -> float:
    """+/- range (m) every cart can move by together and stay clear of the stops."""
    half_track = scenario.platform.track_length_m / 2
    room = []
    for cart in scenario.platform.carts:
        free = half_track - cart.length_m / 2 - MARGIN_M
        room += [free - cart.position_m, free + cart.position_m]
    return 0.9 * max(min(room), 0.0)


def excitation_profile(scenario, period_s: float = 0.01) -> Profile:
    """The profile of the module docstring, sampled every ``period_s``."""
    amplitude = common_amplitude_m(scenario)
    if amplitude < 0.005:
        from mjbench.errors import MjbenchInputError

        raise MjbenchInputError(f"the carts have {amplitude * 1000:.1f} mm of common room on the track; "
                                "an identification profile needs at least 5 mm (move the carts apart)")
    pieces = [np.zeros(int(1.0 / period_s))]  # 1 s at rest: the loop settles
    for speed in SLOW_SPEEDS_M_S + FAST_SPEEDS_M_S:
        leg = min(amplitude, speed * SLOW_LEG_S)
        pieces.append(_triangle(leg, speed, period_s))
    levels = np.linspace(-amplitude, amplitude, 5)
    for level in [*levels, *levels[::-1][1:]]:
        pieces.append(np.full(int(DWELL_S / period_s), level))
    pieces.append(np.full(int(DWELL_S / period_s), 0.0))
    for step in (0.001, 0.003):
        for level in (step, 0.0, -step, 0.0):
            pieces.append(np.full(int(DWELL_S / period_s), level))
    setpoint = np.concatenate(pieces)
    time = np.arange(setpoint.size) * period_s
    return Profile(time, {cart.name: setpoint.copy() for cart in scenario.platform.carts})


def _triangle(amplitude: float, speed: float, period_s: float) -> np.ndarray:
    """0 -> +A -> -A -> 0 at ``speed`` (m/s)."""
    leg = max(int(round(amplitude / speed / period_s)), 1)
    up = np.linspace(0.0, amplitude, leg, endpoint=False)
    down = np.linspace(amplitude, -amplitude, 2 * leg, endpoint=False)
    back = np.linspace(-amplitude, 0.0, leg, endpoint=False)
    return np.concatenate([up, down, back])


def hanging_scenario(scenario):
    """The scenario with every pendulum hanging down (initial angle pi), as in the experiment."""
    carts = tuple(c.model_copy(update={"initial_angle_rad": np.pi}) if c.pendulum != "none" else c
                  for c in scenario.platform.carts)
    return scenario.model_copy(update={"platform": scenario.platform.model_copy(update={"carts": carts})})


def simulate_profile(scenario, profile: Profile, *, noise_position_m: float = 0.0, noise_angle_rad: float = 0.0,
                     seed: int = 0, record_every: int = 1, before_step=None) -> MeasuredLog:
    """Run the experiment on the scenario's plant: a PD position loop on the encoders
    (quantized, the scenario's velocity filter), the voltage clipped to the motor's limit,
    pendulums hanging. Returns the log the lab would record: the applied voltage and the
    encoder readings (plus Gaussian noise of the given RMS), every ``record_every`` control ticks.

    Args:
        before_step: optional ``f(model, data)`` called before every physics step (a test's way
            to give the plant an effect the model does not have, e.g. friction that depends on
            position).
    """
    import mujoco

    from mjbench.platform.builder import build_plant
    from mjbench.platform.sensors import CartSensors, quantize
    from mjbench.scenario.parts import plant_parts, sensor_parts

    plant_scenario = hanging_scenario(scenario)
    plant = build_plant(plant_parts(plant_scenario))
    model, data = plant.model, plant.make_data()
    period = scenario.control.period_s
    substeps = int(round(period / scenario.physics.timestep_s))
    sensors = CartSensors(plant.carts, sensor_parts(scenario.sensors), period)
    sensors.reset(data)
    limit = float(scenario.platform.motor.voltage_limit_v)
    ticks = int(profile.time_s[-1] / period) + 1
    tick_times = np.arange(ticks) * period
    setpoints = np.stack([np.interp(tick_times, profile.time_s, profile.setpoint_m[c.name]) for c in plant.carts], axis=1)
    recorded = np.arange(0, ticks, record_every)
    voltage = np.zeros((recorded.size, len(plant.carts)))
    exact = np.zeros((recorded.size, 2 * len(plant.carts)))  # slide and hinge qpos per cart
    qpos_columns = [c.slide_qpos for c in plant.carts] + [c.hinge_qpos if c.has_pendulum else c.slide_qpos for c in plant.carts]
    actuators = [c.actuator for c in plant.carts]
    rate_index = [2 if c.has_pendulum else 1 for c in plant.carts]
    kp, kd = POSITION_GAIN_V_PER_M, VELOCITY_GAIN_V_S_PER_M
    row = 0
    for tick in range(ticks):
        readings = sensors.measure(data)
        target = setpoints[tick]
        u = [min(max(kp * (target[k] - reading[0]) - kd * reading[rate_index[k]], -limit), limit)
             for k, reading in enumerate(readings)]
        if row < recorded.size and recorded[row] == tick:
            exact[row] = data.qpos[qpos_columns]
            voltage[row] = u
            row += 1
        data.ctrl[actuators] = u
        for _ in range(substeps):
            if before_step is not None:
                before_step(model, data)
            mujoco.mj_step(model, data)
    config = scenario.sensors
    n = len(plant.carts)
    position = quantize(exact[:, :n], config.cart_encoder_m_per_count)
    angle = quantize(exact[:, n:], config.pendulum_encoder_rad_per_count)
    rng = np.random.default_rng(seed)
    if noise_position_m:
        position = position + rng.normal(0.0, noise_position_m, position.shape)
    if noise_angle_rad:
        angle = angle + rng.normal(0.0, noise_angle_rad, angle.shape)
    carts = {cart.name: CartLog(voltage[:, k].copy(), position[:, k].copy(),
                                angle[:, k].copy() if cart.has_pendulum else None)
             for k, cart in enumerate(plant.carts)}
    return MeasuredLog(time_s=tick_times[recorded], carts=carts, source=f"simulated {scenario.name}")


__all__ = ["Profile", "excitation_profile", "simulate_profile", "common_amplitude_m", "hanging_scenario"]
