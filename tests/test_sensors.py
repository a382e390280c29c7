"""Encoder quantization and the derivative filter (mjbench/platform/sensors.py)."""

import math

import numpy as np
import pytest
from hypothesis import given, strategies as st

from mjbench.platform.parameters import CART_ENCODER_M_PER_COUNT, PENDULUM_ENCODER_RAD_PER_COUNT
from mjbench.platform.sensors import DerivativeFilter, quantize
from mjbench.scenario.parts import plant_parts, sensor_parts
from fast_path import fast_path_or_skip


@given(st.floats(min_value=-1.0, max_value=1.0, allow_nan=False))
def test_quantized_reading_is_a_whole_count_within_half_a_count(x):
    reading = float(quantize(x, CART_ENCODER_M_PER_COUNT))
    counts = reading / CART_ENCODER_M_PER_COUNT
    assert abs(counts - round(counts)) < 1e-6
    assert abs(reading - x) <= 0.5 * CART_ENCODER_M_PER_COUNT + 1e-15


def test_pendulum_encoder_has_4096_counts_per_revolution():
    assert quantize(2 * math.pi, PENDULUM_ENCODER_RAD_PER_COUNT) / PENDULUM_ENCODER_RAD_PER_COUNT == 4096
    # below half a count the reading is zero: small pendulum motions are invisible
    assert quantize(0.49 * PENDULUM_ENCODER_RAD_PER_COUNT, PENDULUM_ENCODER_RAD_PER_COUNT) == 0.0


def test_filter_recovers_the_slope_of_a_ramp():
    period = 1e-3
    f = DerivativeFilter(cutoff_hz=50.0, period_s=period, size=1)
    f.reset(np.zeros(1))
    slope = 0.37
    for k in range(1, 400):
        v = f.update(np.array([slope * k * period]))
    assert abs(v[0] - slope) < 1e-9


def test_filter_frequency_response_matches_the_bilinear_closed_form():
    """Simulated steady-state gain at 5 Hz equals |H(e^{jwT})| of the Tustin filter, and is close to
    the continuous w_c w / sqrt(w^2 + w_c^2) well below the Nyquist rate."""
    period, cutoff, f_in = 1e-3, 50.0, 5.0
    f = DerivativeFilter(cutoff_hz=cutoff, period_s=period, size=1)
    f.reset(np.zeros(1))
    t = np.arange(0, 4.0, period)
    out = np.array([f.update(np.array([math.sin(2 * math.pi * f_in * tk)]))[0] for tk in t])
    steady = out[t > 2.0]
    measured_gain = (steady.max() - steady.min()) / 2
    discrete = abs(f.frequency_response(f_in, period))
    w, wc = 2 * math.pi * f_in, 2 * math.pi * cutoff
    continuous = wc * w / math.hypot(w, wc)
    assert abs(measured_gain - discrete) / discrete < 2e-3
    assert abs(discrete - continuous) / continuous < 5e-3


def test_filter_channels_are_independent():
    f = DerivativeFilter(cutoff_hz=20.0, period_s=1e-3, size=2)
    f.reset(np.zeros(2))
    for k in range(1, 100):
        v = f.update(np.array([0.1 * k * 1e-3, 0.0]))
    assert v[1] == 0.0 and v[0] > 0.05


# --- the second-order derivative filter (sensors.velocity_filter_order: 2) ----------------

def test_second_order_filter_is_the_bilinear_image_of_its_analog_transfer_function():
    """Tustin maps the analog H(s) = w_c^2 s / (s^2 + 2 zeta w_c s + w_c^2) exactly onto the
    discrete H at the pre-warped frequency Omega = (2 / T) tan(w T / 2)."""
    from mjbench.platform.sensors import SecondOrderDerivativeFilter

    period, cutoff, zeta = 1e-3, 50.0, 0.9
    f = SecondOrderDerivativeFilter(cutoff, zeta, period, 1)
    wc = 2 * math.pi * cutoff
    for f_in in (0.5, 5.0, 50.0, 200.0, 450.0):
        omega = (2 / period) * math.tan(math.pi * f_in * period)
        s = 1j * omega
        analog = wc * wc * s / (s * s + 2 * zeta * wc * s + wc * wc)
        assert abs(f.frequency_response(f_in, period) - analog) < 1e-9 * max(1.0, abs(analog))
    # a differentiator below the corner, a roll-off above it (-20 dB/decade, unlike the first order's plateau)
    assert abs(abs(f.frequency_response(0.5, period)) / (2 * math.pi * 0.5) - 1) < 1e-3
    assert abs(f.frequency_response(450.0, period)) < 0.12 * abs(DerivativeFilter(cutoff, period, 1).frequency_response(450.0, period))


def test_second_order_filter_recovers_the_slope_and_starts_at_rest():
    from mjbench.platform.sensors import SecondOrderDerivativeFilter

    f = SecondOrderDerivativeFilter(50.0, 0.9, 1e-3, 2)
    f.reset(np.array([0.2, -0.1]))
    assert np.array_equal(f.update(np.array([0.2, -0.1])), [0.0, 0.0])  # no kick from the start value
    slope = 0.37
    for k in range(1, 600):
        v = f.update(np.array([0.2 + slope * k * 1e-3, -0.1]))
    assert abs(v[0] - slope) < 1e-9 and v[1] == 0.0


def test_second_order_filter_in_the_compiled_controller_matches_the_reference():
    from mjbench.scenario import load_scenario
    from mjbench.runner import run_scenario

    fast_path_or_skip("needs a C compiler")
    overrides = ["duration=6", "analysis.window_start_s=1", "adaptation.switch_time_s=2", "leader.command.start_s=1",
                 "sensors.velocity_filter_order=2", "sensors.velocity_filter_damping=0.7"]
    ref = run_scenario(load_scenario("scenarios/paper.yaml", overrides + ["controller.implementation=reference"]), progress=False)
    got = run_scenario(load_scenario("scenarios/paper.yaml", overrides + ["controller.implementation=fast"]), progress=False)
    for name in ("output_m", "reference_output_m", "angle_rad", "voltage_v", "weight_norm"):
        assert np.array_equal(getattr(ref.series, name), getattr(got.series, name), equal_nan=True), name
    first = run_scenario(load_scenario("scenarios/paper.yaml", overrides[:4] + ["sensors.velocity_filter_order=1"]), progress=False)
    assert not np.array_equal(first.series.voltage_v, got.series.voltage_v)  # the order is used


# --- per-channel cutoffs (sensors.cart_/pendulum_velocity_filter_cutoff_hz) ---------------

def _analog_derivative_filter(order: int, cutoff_hz: float, zeta: float, f_in: float, period: float) -> complex:
    """The analog H(s) at the Tustin pre-warped frequency: the discrete filter's closed form."""
    s = 1j * (2 / period) * math.tan(math.pi * f_in * period)
    wc = 2 * math.pi * cutoff_hz
    return wc * s / (s + wc) if order == 1 else wc * wc * s / (s * s + 2 * zeta * wc * s + wc * wc)


@pytest.mark.parametrize("order", [1, 2])
def test_each_sensor_channel_is_filtered_at_its_own_cutoff(order):
    """CartSensors on the paper's three carts, cart channels at 50 Hz and pendulum channels at
    10 Hz (one Quanser IP02 set-up): each channel's steady-state response to a sine, fed through
    the sensors' own filter, is the bilinear closed form at its kind's cutoff, not the other's."""
    from mjbench.platform.builder import build_plant
    from mjbench.platform.sensors import CartSensors
    from mjbench.scenario import load_scenario

    overrides = [f"sensors.velocity_filter_order={order}", "sensors.cart_velocity_filter_cutoff_hz=50",
                 "sensors.pendulum_velocity_filter_cutoff_hz=10"]
    scenario = load_scenario("scenarios/paper.yaml", overrides)
    period, zeta = scenario.control.period_s, scenario.sensors.velocity_filter_damping
    sensors = CartSensors(build_plant(plant_parts(scenario)).carts, sensor_parts(scenario.sensors), period)
    index = sensors.channel_index(("agent1", "agent2", "agent3"))
    carts = [channels["position"] for channels in index.values()]
    pendulums = [channels["angle"] for channels in index.values() if "angle" in channels]
    assert sorted(carts + pendulums) == list(range(5)) and len(pendulums) == 2
    expected_cutoff = {**{ch: 50.0 for ch in carts}, **{ch: 10.0 for ch in pendulums}}
    for f_in in (2.0, 10.0, 30.0):
        sensors.filter.reset(np.zeros(5))
        t = np.arange(0.0, 3.0, period)
        out = np.array([sensors.filter.update_floats([math.sin(2 * math.pi * f_in * tk)] * 5) for tk in t])
        steady = out[t > 1.5]
        # the sine's amplitude and phase at the output: least squares on sin and cos
        basis = np.column_stack([np.sin(2 * math.pi * f_in * t[t > 1.5]), np.cos(2 * math.pi * f_in * t[t > 1.5])])
        coefficients = np.linalg.lstsq(basis, steady, rcond=None)[0]
        measured = coefficients[0] + 1j * coefficients[1]  # H(jw) = a + j b for a sin + b cos
        for ch, cutoff in expected_cutoff.items():
            own = _analog_derivative_filter(order, cutoff, zeta, f_in, period)
            other = _analog_derivative_filter(order, 60.0 - cutoff, zeta, f_in, period)
            assert abs(measured[ch] - own) < 1e-3 * abs(own), (f_in, ch, measured[ch], own)
            assert abs(own - other) > 0.05 * abs(own)  # the two cutoffs are told apart at f_in
            assert abs(sensors.filter.frequency_response(f_in, period, ch) - own) < 1e-9 * abs(own)


def test_a_bare_channel_count_is_refused_when_the_cutoffs_differ():
    from mjbench.platform.sensors import velocity_filter
    from mjbench.scenario.schema import SensorConfig

    same = velocity_filter(sensor_parts(SensorConfig()), 1e-3, 3)
    assert same.cutoff_hz == [10.0] * 3
    with pytest.raises(ValueError, match="differ"):
        velocity_filter(sensor_parts(SensorConfig(cart_velocity_filter_cutoff_hz=50.0)), 1e-3, 3)
    assert velocity_filter(sensor_parts(SensorConfig(cart_velocity_filter_cutoff_hz=50.0)), 1e-3, ["pendulum", "cart"]).cutoff_hz == [10.0, 50.0]


def test_the_default_filter_is_quanser_s_ip02_set_up():
    """SETUP_IP02_SIP: 2nd order, w_c = 2 pi 10 rad/s, zeta 0.9, on every encoder channel."""
    from mjbench.scenario import load_scenario
    from mjbench.scenario.schema import SensorConfig

    for config in (SensorConfig(), load_scenario("scenarios/paper.yaml").sensors, load_scenario("scenarios/paper_ring.yaml").sensors):
        assert (config.velocity_filter_order, config.velocity_filter_cutoff_hz, config.velocity_filter_damping) == (2, 10.0, 0.9)
        assert config.channel_cutoff_hz("cart") == config.channel_cutoff_hz("pendulum") == 10.0


@pytest.mark.parametrize("order", [1, 2])
def test_per_channel_cutoffs_in_the_compiled_controller_match_the_reference(order):
    """Cart channels at 50 Hz, pendulum channels at 10 Hz: the compiled controller's per-channel
    coefficients give the Python controller's run bit for bit, and differ from one cutoff for all."""
    from mjbench.scenario import load_scenario
    from mjbench.runner import run_scenario

    fast_path_or_skip("needs a C compiler")
    overrides = ["duration=6", "analysis.window_start_s=1", "adaptation.switch_time_s=2", "leader.command.start_s=1",
                 f"sensors.velocity_filter_order={order}"]
    split = ["sensors.cart_velocity_filter_cutoff_hz=50", "sensors.pendulum_velocity_filter_cutoff_hz=10"]
    ref = run_scenario(load_scenario("scenarios/paper.yaml", overrides + split + ["controller.implementation=reference"]), progress=False)
    got = run_scenario(load_scenario("scenarios/paper.yaml", overrides + split + ["controller.implementation=fast"]), progress=False)
    for name in ("output_m", "reference_output_m", "angle_rad", "voltage_v", "weight_norm"):
        assert np.array_equal(getattr(ref.series, name), getattr(got.series, name), equal_nan=True), name
    common = run_scenario(load_scenario("scenarios/paper.yaml", overrides + ["controller.implementation=fast"]), progress=False)
    assert not np.array_equal(common.series.voltage_v, got.series.voltage_v)  # the per-channel cutoffs are used
