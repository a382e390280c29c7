"""The CBF safety filter (mjbench.safety): its model against the design model and the MuJoCo
plant, its bounds against hand-computed closed forms, and whole runs: a law that drives at 3 V
into the stop and the neighbours, with and without the filter; the paper scenario the same bit
for bit with the filter on and off; what it reports."""

from __future__ import annotations

import json
import math
from pathlib import Path
from types import SimpleNamespace

import mujoco
import numpy as np
import pytest

from mjbench.laws import Command, Law
from mjbench.platform.builder import build_plant
from mjbench.platform.design_model import design_model
from mjbench.runner import run_scenario
from mjbench.safety.cbf import CbfSafetyFilter
from mjbench.safety.model import CartAcceleration
from mjbench.safety.parts import FilterParts, RangeSensorParts
from mjbench.scenario import load_scenario, load_scenario_text
from mjbench.scenario.parts import plant_parts

REPO = Path(__file__).resolve().parents[1]
PAPER = REPO / "scenarios" / "paper.yaml"
SHORT = ["analysis.window_start_s=1", "leader.command.start_s=0.5", "leader.command.half_period_s=1"]
FILTER = ["safety.filter.kind=cbf", "safety.filter.spacing_m=0.03", "safety.filter.range_sensor={}"]


def _single_cart(pendulum: str):
    return load_scenario_text(f"platform:\n  carts: [{{name: a, position_m: 0.0, pendulum: {pendulum}}}]\n").nominal()


def _model_of(scenario, k=0):
    plant = plant_parts(scenario)
    cart = plant.carts[k]
    return CartAcceleration(cart.cart, plant.motor, cart.pendulum, plant.gravity_m_s2), cart, plant


# --- the model: a = f + b u ---------------------------------------------------------------


@pytest.mark.parametrize("pendulum", ["long", "medium", "none"])
def test_the_model_at_upright_is_the_design_models_cart_row(pendulum):
    model, cart, plant = _model_of(_single_cart(pendulum))
    design = design_model(cart.cart, plant.motor, cart.pendulum, plant.gravity_m_s2)
    row = 2 if cart.pendulum is not None else 1
    rng = np.random.default_rng(3)
    for _ in range(5):
        state = rng.normal(size=design.n_states) * 0.3
        if cart.pendulum is not None:
            state[1] = 0.0  # upright: the nonlinear model equals the linear one exactly
        f, b = model.coefficients(state)
        assert b == pytest.approx(design.B[row, 0], rel=1e-12)
        assert f == pytest.approx(design.A[row] @ state, rel=1e-12, abs=1e-12)


def test_the_models_slope_in_the_angle_is_the_design_models():
    """A finite difference in theta at upright gives A[2, 1] (the sign of the gravity coupling)."""
    model, cart, plant = _model_of(_single_cart("long"))
    design = design_model(cart.cart, plant.motor, cart.pendulum, plant.gravity_m_s2)
    eps = 1e-6
    slope = (model.coefficients([0, eps, 0, 0])[0] - model.coefficients([0, -eps, 0, 0])[0]) / (2 * eps)
    assert slope == pytest.approx(design.A[2, 1], rel=1e-6)


@pytest.mark.parametrize("pendulum", ["long", "medium"])
def test_the_model_matches_the_nominal_mujoco_plant_far_from_upright(pendulum):
    """The cart's acceleration MuJoCo computes for the nominal plant (no friction, no cable) at a
    tilted, moving state, against f + b u: the nonlinear terms, not only the linearization."""
    scenario = _single_cart(pendulum)
    model, _, _ = _model_of(scenario)
    plant = build_plant(plant_parts(scenario))
    index = plant.carts[0]
    data = plant.make_data()
    for theta, xd, thd, u in [(0.6, 0.2, -1.5, 2.0), (-1.1, -0.3, 2.5, -4.0), (0.25, 0.0, 0.0, 0.0)]:
        mujoco.mj_resetData(plant.model, data)
        data.qpos[index.hinge_qpos] = theta
        data.qvel[index.slide_dof] = xd
        data.qvel[index.hinge_dof] = thd
        data.ctrl[index.actuator] = u
        mujoco.mj_forward(plant.model, data)
        f, b = model.coefficients([0.0, theta, xd, thd])
        assert data.qacc[index.slide_dof] == pytest.approx(f + b * u, rel=5e-3, abs=1e-3)


def test_the_model_solves_the_lagrange_equations():
    """Against numpy's solve of the 2x2 mass matrix at random states."""
    model, cart, plant = _model_of(_single_cart("medium"))
    m, l, J_p, B_p, g = model.m, model.l, model.J_p, model.B_p, model.g
    rng = np.random.default_rng(7)
    for _ in range(20):
        theta, xd, thd, u = rng.uniform(-1.5, 1.5), rng.normal(), rng.normal() * 3, rng.normal() * 5
        M = np.array([[model.J_eq + m, -m * l * math.cos(theta)], [-m * l * math.cos(theta), J_p + m * l * l]])
        rhs = np.array([model.b_u * u - model.B_e * xd - m * l * math.sin(theta) * thd ** 2,
                        m * g * l * math.sin(theta) - B_p * thd])
        xdd = np.linalg.solve(M, rhs)[0]
        f, b = model.coefficients([0.0, theta, xd, thd])
        assert f + b * u == pytest.approx(xdd, rel=1e-10, abs=1e-12)


# --- the bounds, by hand --------------------------------------------------------------------

ALPHA, BRAKE, MARGIN, SPACING = 10.0, 2.0, 0.02, 0.03


def _filter(spacing=None, noise=0.0, limit=10.0):
    """A filter over the paper's three carts (starts -0.3, 0, 0.3 m; 0.1 m bodies; 1.02 m track)."""
    scenario = load_scenario(PAPER)
    plant = plant_parts(scenario)
    carts = [SimpleNamespace(name=c.name, slide_qpos=k) for k, c in enumerate(plant.carts)]
    sensor = RangeSensorParts(1e-4, noise, 10.0) if spacing is not None else None
    parts = FilterParts(MARGIN, spacing, ALPHA, BRAKE, sensor)
    chosen = CbfSafetyFilter(parts, plant, carts, 0.001, limit, seed=1)
    apply = chosen.apply

    def apply_with_the_readings_velocity(t, data, readings, commanded):
        """The closed forms below are written with the readings' xdot as the filter's velocity
        (its own derivative filter of the position is tested on its own)."""
        chosen.velocity_filter.update_floats = lambda positions: [float(r[2] if len(r) == 4 else r[1]) for r in readings]
        return apply(t, data, readings, commanded)
    chosen.apply = apply_with_the_readings_velocity
    return chosen, plant


def _data(offsets=(0.0, 0.0, 0.0)):
    return SimpleNamespace(qpos=np.array(offsets, dtype=float))


def _readings(x=0.0, v=0.0, theta=0.0, thd=0.0):
    return [np.array([x, theta, v, thd]), np.array([0.0, 0.0]), np.array([0.0, 0.0, 0.0, 0.0])]


def _allowed(d, w, brake=BRAKE):
    """A(d, w) of the module docstring, written out again."""
    h = d - w * w / (2 * brake)
    return brake * (ALPHA * h - w) / w


def test_far_from_every_boundary_the_laws_voltage_passes_as_the_same_object():
    chosen, _ = _filter()
    chosen.reset(_data())
    command = [3.25, -1.5, 7.0]
    out = chosen.apply(0.0, _data(), _readings(v=0.3), command)
    assert all(a is b for a, b in zip(out, command))
    assert chosen.report()["interventions_time_s"] == 0.0 and chosen.events == []


def test_the_right_stop_bound_is_the_closed_form_and_the_event_names_it():
    chosen, plant = _filter()
    model, _, _ = _model_of(load_scenario(PAPER), 0)
    chosen.reset(_data())
    # agent1 starts at -0.3 m; put it 0.05 m short of its margin to the right stop, moving right at 0.6 m/s
    upper = 0.51 - MARGIN - 0.05
    x = upper - 0.05 - (-0.3)
    s = _readings(x=x, v=0.6, theta=0.1, thd=-0.4)
    f, b = model.coefficients(s[0])
    expected = (_allowed(0.05, 0.6) - f) / b
    assert -10.0 < expected < 8.0  # the bound binds and lies inside the voltage limit
    out = chosen.apply(0.5, _data(), s, [8.0, 0.0, 0.0])
    assert out[0] == pytest.approx(expected, rel=1e-12)
    report = chosen.report()["agents"]["agent1"]
    assert report["interventions_max_change_v"] == pytest.approx(8.0 - expected, rel=1e-12)
    assert report["interventions_integral_v_s"] == pytest.approx((8.0 - expected) * 0.001, rel=1e-12)
    [event] = chosen.events
    assert (event.kind, event.agent, event.time_s) == ("safety_filter_active", "agent1", 0.5)
    assert event.detail.startswith("right_stop bound") and f"{8.0 - expected:.3f} V" in event.detail
    # a smaller command passes untouched; moving away from that stop, 8 V passes too
    assert chosen.apply(0.501, _data(), s, [expected - 0.5, 0.0, 0.0])[0] == expected - 0.5
    assert chosen.apply(0.502, _data(), _readings(x=x, v=-0.6), [8.0, 0.0, 0.0])[0] == 8.0


def test_the_left_stop_bound_mirrors_the_right():
    chosen, _ = _filter()
    model, _, _ = _model_of(load_scenario(PAPER), 2)
    chosen.reset(_data())
    upper = 0.51 - MARGIN - 0.05
    x = -(upper - 0.04) - 0.3  # agent3 starts at +0.3 m: 0.04 m from its left margin
    s = [np.array([0.0, 0.0, 0.0, 0.0]), np.array([0.0, 0.0]), np.array([x, -0.05, -0.5, 0.3])]
    f, b = model.coefficients(s[2])
    expected = (-_allowed(0.04, 0.5) - f) / b
    out = chosen.apply(0.0, _data(), s, [0.0, 0.0, -9.0])
    assert out[2] == pytest.approx(expected, rel=1e-12) and out[2] > -9.0
    assert chosen.events[0].detail.startswith("left_stop bound")


def test_a_bound_beyond_the_voltage_limit_is_no_action_and_the_limit_stays_the_dacs():
    chosen, _ = _filter(limit=0.1)
    model, _, _ = _model_of(load_scenario(PAPER), 0)
    chosen.reset(_data())
    upper = 0.51 - MARGIN - 0.05
    s = _readings(x=upper - 0.001 + 0.3, v=0.1)  # agent1 1 mm from its margin at 0.1 m/s
    f, b = model.coefficients(s[0])
    bound = (_allowed(0.001, 0.1) - f) / b
    assert bound < -0.1  # the barrier asks for more braking than 0.1 V gives
    out = chosen.apply(0.0, _data(), s, [-25.0, 0.0, 0.0])
    assert out[0] == -25.0  # the law's voltage (the DAC clips it to -0.1 V later): nothing to change
    assert chosen.report()["agents"]["agent1"]["interventions_time_s"] == 0.0
    # a command the bound cuts goes to the bound, here beyond the limit: to the limit
    out = chosen.apply(0.001, _data(), s, [25.0, 0.0, 0.0])
    assert out[0] == -0.1
    assert chosen.report()["agents"]["agent1"]["interventions_max_change_v"] == pytest.approx(0.2)


def test_spacing_is_split_between_the_pair_and_acts_only_while_closing():
    chosen, _ = _filter(spacing=SPACING)
    plant_model = [_model_of(load_scenario(PAPER), k)[0] for k in range(3)]
    chosen.reset(_data())
    # agent1 and agent2 close at 0.2 m/s... set the range sensor's rate by hand
    chosen.gap_rates_m_s = [-0.2, 0.0]
    chosen.rate_filter.update_floats = lambda gaps: [-0.2, 0.0]
    offsets = (0.16, 0.0, 0.0)  # agent1's body 0.04 m from agent2's: 0.01 m over the spacing
    s = _readings(x=0.16, v=0.1)
    gap = 0.2 - 0.16
    out = chosen.apply(0.0, _data(offsets), s, [6.0, -6.0, 0.0])
    half = 0.5 * _allowed(round(gap / 1e-4) * 1e-4 - SPACING, 0.2, 2 * BRAKE)
    f1, b1 = plant_model[0].coefficients(s[0])
    f2, b2 = plant_model[1].coefficients(s[1])
    assert out[0] == pytest.approx((half - f1) / b1, rel=1e-9)
    assert out[1] == pytest.approx((-half - f2) / b2, rel=1e-9)
    assert out[2] == 0.0
    details = sorted(e.detail.split(" bound")[0] for e in chosen.events)
    assert details == ["spacing to agent1", "spacing to agent2"]
    # opening instead of closing: no spacing bound
    chosen.rate_filter.update_floats = lambda gaps: [0.2, 0.0]
    out = chosen.apply(0.5, _data(offsets), s, [6.0, -6.0, 0.0])
    assert out[:2] == [6.0, -6.0]


def test_squeezed_between_conflicting_bounds_it_takes_the_midpoint_and_counts_it():
    chosen, _ = _filter(spacing=SPACING)
    chosen.reset(_data())
    chosen.rate_filter.update_floats = lambda gaps: [-0.5, -0.5]  # both neighbours close in on agent2
    out = chosen.apply(0.0, _data((0.165, 0.0, -0.165)), _readings(), [0.0, 2.0, 0.0])
    f, b = _model_of(load_scenario(PAPER), 1)[0].coefficients([0.0, 0.0])
    gap = round((0.2 - 0.165) / 1e-4) * 1e-4
    half = 0.5 * _allowed(gap - SPACING, 0.5, 2 * BRAKE)
    lo, hi = (-half - f) / b, (half - f) / b
    assert lo > hi
    assert out[1] == pytest.approx(0.5 * (lo + hi), abs=1e-12)
    assert chosen.report()["agents"]["agent2"]["infeasible_time_s"] == pytest.approx(0.001)
    assert [e.detail.split(" bound")[0] for e in chosen.events if e.agent == "agent2"] == ["squeezed"], chosen.events


def test_beside_a_neighbour_pinned_at_its_wall_a_cart_takes_the_pairs_whole_condition():
    chosen, _ = _filter(spacing=SPACING)
    chosen.reset(_data())
    upper = 0.51 - MARGIN - 0.05
    # agent3 (starts at 0.3) at its right margin, agent2 0.05 m from it and closing at 0.3 m/s
    x3 = upper - 0.3
    x2 = (upper - 0.05 - 0.1) - 0.0
    chosen.rate_filter.update_floats = lambda gaps: [0.0, -0.3]
    readings = [np.array([0.0, 0.0, 0.0, 0.0]), np.array([x2, 0.3]), np.array([x3, 0.0, 0.0, 0.0])]
    out = chosen.apply(0.0, _data((0.0, x2, x3)), readings, [0.0, 6.0, 0.0])
    f2, b2 = _model_of(load_scenario(PAPER), 1)[0].coefficients([x2, 0.3])
    gap = round(0.05 / 1e-4) * 1e-4
    whole = _allowed(gap - SPACING, 0.3, 2 * BRAKE)  # twice the half: agent3 cannot move away
    assert out[1] == pytest.approx((whole - f2) / b2, rel=1e-9)


def test_an_end_stop_bound_wins_over_a_spacing_bound_when_they_conflict():
    """agent3 near its right margin moving right, agent2 closing on it fast from the left: the
    spacing bound wants agent3 to speed away (into the stop), the stop bound to brake: it brakes."""
    chosen, _ = _filter(spacing=SPACING)
    chosen.reset(_data())
    upper = 0.51 - MARGIN - 0.05
    x3 = upper - 0.01 - 0.3  # 1 cm from its margin (not pinned)
    chosen.rate_filter.update_floats = lambda gaps: [0.0, -1.0]
    readings = [np.array([0.0, 0.0, 0.0, 0.0]), np.array([0.0, 0.0]), np.array([x3, 0.0, 0.3, 0.0])]
    offsets = (0.0, 0.3 + x3 - 0.1 - 0.04, x3)  # agent2's body 4 cm behind agent3's
    out = chosen.apply(0.0, _data(offsets), readings, [0.0, 0.0, 0.0])
    f3, b3 = _model_of(load_scenario(PAPER), 2)[0].coefficients(readings[2], 0.3)
    hi = (_allowed(0.01, 0.3) - f3) / b3
    lo = (-0.5 * _allowed(round(0.04 / 1e-4) * 1e-4 - SPACING, 1.0, 2 * BRAKE) - f3) / b3
    assert lo > hi  # the two bounds conflict
    assert out[2] == pytest.approx(hi, rel=1e-12)
    report = chosen.report()["agents"]["agent3"]
    assert report["infeasible_time_s"] == pytest.approx(0.001)
    assert [e.detail.split(" bound")[0] for e in chosen.events if e.agent == "agent3"] == ["right_stop"]


def test_a_nan_passes_unchanged_for_the_watch_to_stop_on():
    chosen, _ = _filter()
    chosen.reset(_data())
    upper = 0.51 - MARGIN - 0.05
    s = _readings(x=upper - 0.01 + 0.3, v=0.5)
    out = chosen.apply(0.0, _data(), s, [math.nan, 0.0, 0.0])
    assert math.isnan(out[0])
    s[0][2] = math.nan
    assert chosen.apply(0.001, _data(), s, [9.0, 0.0, 0.0])[0] == 9.0


def test_actions_closer_than_the_gap_are_one_episode():
    chosen, _ = _filter()
    chosen.reset(_data())
    upper = 0.51 - MARGIN - 0.05
    s = _readings(x=upper - 0.02 + 0.3, v=0.6)
    for t in (0.0, 0.001, 0.05, 0.1, 0.3, 0.301):
        chosen.apply(t, _data(), s, [9.0, 0.0, 0.0])
    report = chosen.report()
    assert [(e["start_s"], e["end_s"]) for e in report["episodes"]] == [(0.0, 0.101), (0.3, 0.302)]
    assert report["agents"]["agent1"]["interventions_episodes"] == 2 and len(chosen.events) == 2
    assert report["agents"]["agent1"]["interventions_time_s"] == pytest.approx(0.006)


def test_the_filters_velocity_is_its_own_derivative_of_the_position_reading_not_the_encoders():
    """A ramp x = 0.4 t in the position reading, a wrong xdot (0) in the readings: after the
    50 Hz filter settles the filter uses 0.4 m/s, and its bound is the closed form with it."""
    from mjbench.platform.sensors import DerivativeFilter

    scenario = load_scenario(PAPER)
    plant = plant_parts(scenario)
    carts = [SimpleNamespace(name=c.name, slide_qpos=k) for k, c in enumerate(plant.carts)]
    chosen = CbfSafetyFilter(FilterParts(MARGIN, None, ALPHA, BRAKE, None, 50.0), plant, carts, 0.001, 10.0)
    reference = DerivativeFilter(50.0, 0.001, 3)
    model = _model_of(scenario, 0)[0]
    upper = 0.51 - MARGIN - 0.05
    x0 = upper - 0.1 + 0.3  # agent1: 0.1 m from its margin at the ramp's start
    reference.reset([x0, 0.0, 0.0])
    for tick in range(200):
        x = x0 + 0.4 * tick * 0.001
        expected_v = reference.update_floats([x, 0.0, 0.0])[0]
        s = _readings(x=x, v=0.0)
        out = chosen.apply(tick * 0.001, _data(), s, [10.0, 0.0, 0.0])
        assert chosen.velocities_m_s[0] == expected_v
    assert expected_v == pytest.approx(0.4, rel=1e-3)
    f, b = model.coefficients(s[0], expected_v)
    d = upper - (-0.3 + x)
    bound = (_allowed(d, expected_v) - f) / b
    assert out[0] == (pytest.approx(bound, rel=1e-12) if bound < 10.0 else 10.0)
    assert bound < 10.0  # it binds: 0.02 m from the margin at 0.4 m/s


def test_the_range_sensor_quantizes_and_adds_its_own_noise():
    chosen, _ = _filter(spacing=SPACING, noise=0.002)
    chosen.reset(_data((0.01234, 0.0, 0.0)))
    readings = [chosen._read_gaps([0.2 - 0.01234])[0] for _ in range(400)]
    assert all(abs(r / 1e-4 - round(r / 1e-4)) < 1e-9 for r in readings)
    assert np.std(readings) == pytest.approx(0.002, rel=0.15)
    assert np.mean(readings) == pytest.approx(0.2 - 0.01234, abs=4e-4)


# --- whole runs -------------------------------------------------------------------------------


class Drive3V(Law):
    """A law that drives every cart at 3 V: into the right stop and into the cart beside it."""

    name = "drive_3v_test"

    def setup(self, context):
        pass

    def step(self, inputs):
        return Command(3.0, 0.0, 0.0)


def _first(result, kind):
    return {e.agent: e.time_s for e in reversed(result.events) if e.kind == kind}


@pytest.fixture(scope="module")
def driven():
    base = ["duration=6", "controller.implementation=reference"] + SHORT
    plain = run_scenario(load_scenario(PAPER, base), progress=False, law=Drive3V)
    filtered = run_scenario(load_scenario(PAPER, base + FILTER), progress=False, law=Drive3V)
    return plain, filtered


def test_a_3v_law_hits_the_stop_and_the_neighbours_without_the_filter(driven):
    plain, _ = driven
    assert "agent3" in _first(plain, "stop_contact")
    assert set(_first(plain, "cart_contact")) >= {"agent2+agent3"}
    assert "safety_filter" not in plain.metrics


def test_behind_the_filter_the_same_law_touches_neither_stop_nor_cart(driven):
    _, filtered = driven
    assert _first(filtered, "stop_contact") == {} and _first(filtered, "cart_contact") == {}
    report = filtered.metrics["safety_filter"]
    agents = report["agents"]
    assert all(a["min_end_margin_m"] > 0.0 for a in agents.values())
    assert all(a["min_spacing_m"] > 0.0 for a in agents.values())
    assert agents["agent3"]["interventions_time_s"] > 0.5
    assert report["interventions_episodes"] == len(_first_all(filtered))
    constraints = {e["constraint"] for e in report["episodes"]}
    assert "right_stop" in constraints and any(c.startswith("spacing to") for c in constraints)


def _first_all(result):
    return [e for e in result.events if e.kind == "safety_filter_active"]


def test_where_the_filter_never_acts_the_run_is_the_same_bit_for_bit():
    base = ["duration=4", "controller.implementation=reference"] + SHORT
    off = run_scenario(load_scenario(PAPER, base), progress=False)
    on = run_scenario(load_scenario(PAPER, base + FILTER), progress=False)
    assert on.metrics["safety_filter"]["interventions_time_s"] == 0.0
    assert on.metrics["safety_filter"]["episodes"] == []
    for name in ("output_m", "angle_rad", "voltage_v", "weight_norm"):
        assert np.array_equal(getattr(off.series, name), getattr(on.series, name), equal_nan=True), name
    plain = {k: v for k, v in on.metrics.items() if k != "safety_filter"}
    assert plain == off.metrics
    assert on.events == off.events


TIGHT = ["safety.filter.kind=cbf", "safety.filter.end_margin_m=0.14", "safety.filter.spacing_m=0.19",
         "safety.filter.range_sensor={}"]


def test_mjbench_run_writes_what_the_filter_did_to_metrics_the_log_the_figures_and_the_report(tmp_path):
    """Margins so tight (1-2 cm of room at the start) that the filter acts on the paper law."""
    import json
    import subprocess
    import sys

    from mjbench.io.html_report import build_report
    from mjbench.io.replay import read_log

    settings = [f"--set={s}" for s in ["duration=4"] + SHORT + TIGHT]
    done = subprocess.run([sys.executable, "-m", "mjbench.cli", "run", "paper", *settings, "--out", str(tmp_path / "run")],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    report = metrics["safety_filter"]
    assert report["interventions_time_s"] > 0 and report["interventions_episodes"] >= 2
    active = [e for e in metrics["events"] if e["kind"] == "safety_filter_active"]
    assert len(active) == report["interventions_episodes"]
    assert {e["constraint"] for e in report["episodes"]} >= {"right_stop"}
    assert "safety_filter_active" in done.stdout
    log = read_log(tmp_path / "run" / "run.mcap")
    assert [{k: v for k, v in e.items() if k != "source"} for e in log.events if e["kind"] == "safety_filter_active"] == active
    html = build_report(tmp_path / "run").html
    assert 'id="safety-filter"' in html
    worst = min(a["min_end_margin_m"] for a in report["agents"].values())
    assert f"{worst * 100:.4f}" in html


@pytest.mark.parametrize("filtered", [False, True])
def test_the_learning_environment_runs_its_policy_behind_the_filter(filtered):
    """A policy that asks for 3 V everywhere: into the stop and the neighbours, unless the filter stops it."""
    pytest.importorskip("pettingzoo")
    from mjbench.envs import parallel_env

    overrides = SHORT + (FILTER if filtered else [])
    env = parallel_env("paper", duration_s=4.0, overrides=overrides, on_failure="continue")
    env.reset(seed=0)
    events, infos = [], {}
    while env.agents:
        _, _, _, _, infos = env.step({name: np.array([3.0]) for name in env.agents})
        events += next(iter(infos.values()))["events"]
    kinds = {e["kind"] for e in events}
    metrics = next(iter(infos.values()))["metrics"]
    if not filtered:
        assert "stop_contact" in kinds and "cart_contact" in kinds and "safety_filter" not in metrics
        return
    assert "stop_contact" not in kinds and "cart_contact" not in kinds
    assert "safety_filter_active" in kinds
    report = metrics["safety_filter"]
    assert report["interventions_time_s"] > 0 and report["interventions_episodes"] == sum(
        e["kind"] == "safety_filter_active" for e in events)


@pytest.mark.parametrize("implementation", ["reference", "fast"])
def test_the_run_log_carries_the_filtered_voltage_where_a_filter_ran(tmp_path, implementation):
    """/run.agents.NAME.u_filtered_v: the law's voltage where the filter let it pass, the bound where
    it acted; the compiled controller logs the same values as the reference."""
    from mjbench.io import McapSink, read_log

    if implementation == "fast":
        from fast_path import fast_path_or_skip

        fast_path_or_skip()
    scenario = load_scenario(PAPER, ["duration=4", f"controller.implementation={implementation}"] + SHORT + TIGHT)
    result = run_scenario(scenario, progress=False, sinks=(McapSink(tmp_path / "run.mcap"),))
    log = read_log(tmp_path / "run.mcap")
    episodes = result.metrics["safety_filter"]["episodes"]
    assert episodes
    for k, name in enumerate(result.series.agents):
        signals = log.agent_signals[name]
        law, filtered, t = signals["u_commanded_v"], signals["u_filtered_v"], signals["time_s"]
        inside = np.zeros(t.shape, dtype=bool)
        for e in episodes:
            if e["agent"] == name:
                inside |= (t >= e["start_s"] - 1e-9) & (t < e["end_s"] - 1e-9)
        assert np.array_equal(filtered[~inside], law[~inside])  # passed unchanged outside the episodes
        if name == "agent3":
            assert np.any(filtered[inside] != law[inside])
    if implementation == "fast":
        reference = load_scenario(PAPER, ["duration=4", "controller.implementation=reference"] + SHORT + TIGHT)
        run_scenario(reference, progress=False, sinks=(McapSink(tmp_path / "reference.mcap"),))
        other = read_log(tmp_path / "reference.mcap")
        for name in result.series.agents:
            assert np.array_equal(log.agent_signals[name]["u_filtered_v"], other.agent_signals[name]["u_filtered_v"])
    plain = run_scenario(load_scenario(PAPER, ["duration=2", "controller.implementation=reference"] + SHORT),
                         progress=False, sinks=(McapSink(tmp_path / "plain.mcap"),))
    assert "u_filtered_v" not in read_log(tmp_path / "plain.mcap").agent_signals["agent1"] and plain.steps


def test_the_foxglove_layout_plots_the_filter_where_the_log_has_it(tmp_path):
    from mjbench.io import McapSink
    from mjbench.io.foxglove_layout import log_fields, run_layout

    scenario = load_scenario(PAPER, ["duration=1.5", "analysis.window_start_s=0.5", "controller.implementation=reference"] + TIGHT)
    run_scenario(scenario, progress=False, sinks=(McapSink(tmp_path / "run.mcap"),))
    fields = log_fields(tmp_path / "run.mcap")
    layout = run_layout(fields)
    panel = layout["configById"]["Plot!safety_filter"]
    paths = [p["value"] for p in panel["paths"]]
    assert "/run.agents.agent3.u_filtered_v" in paths and "/run.agents.agent3.u_commanded_v" in paths
    for path in paths:  # every series names a field the log's schema has
        topic, field = path.split(".", 1)
        assert field in fields[topic]
    assert "Plot!safety_filter" in json.dumps(layout["layout"])


STUCK = REPO / "scenarios" / "adverse" / "sensor_stuck.yaml"
STUCK_SHORT = ["duration=40", "faults.0.start_s=5", "faults.0.end_s=30", "controller.implementation=fast"]


@pytest.fixture(scope="module")
def stuck():
    """adverse/sensor_stuck shortened (agent 2's encoder frozen 5-30 s), without and with the filter."""
    from fast_path import fast_path_or_skip

    fast_path_or_skip()
    plain = run_scenario(load_scenario(STUCK, STUCK_SHORT), progress=False)
    filtered = run_scenario(load_scenario(STUCK, STUCK_SHORT + FILTER), progress=False)
    return plain, filtered


def test_with_a_frozen_encoder_the_carts_collide_without_the_filter_and_not_behind_it(stuck):
    plain, filtered = stuck
    assert "agent2+agent3" in _first(plain, "cart_contact")
    assert _first(filtered, "cart_contact") == {} and _first(filtered, "stop_contact") == {}
    report = filtered.metrics["safety_filter"]
    assert min(a["min_spacing_m"] for a in report["agents"].values()) > 0.02  # asked: 0.03 m
    assert {e["constraint"] for e in report["episodes"] if e["agent"] == "agent2"} >= {"spacing to agent3"}


def test_behind_the_filter_the_pinned_neighbours_pendulum_still_falls(stuck):
    """docs/safety.md's negative result: the filter holds the blind agent 2 off agent 3, but the
    pair's condition is split half and half, so agent 3 is pinned and its pendulum falls (a
    second later than the collision's fall without the filter). A filter that fixes this must
    update docs/safety.md and the README."""
    plain, filtered = stuck
    assert "agent3" in _first(plain, "pendulum_limit")
    fall = _first(filtered, "pendulum_limit").get("agent3")
    assert fall is not None and fall > _first(plain, "pendulum_limit")["agent3"]


def test_replay_finds_the_filters_episodes_in_the_log_for_its_figures(tmp_path):
    from mjbench.io import McapSink, read_log
    from mjbench.io.report import logged_filter_episodes

    scenario = load_scenario(PAPER, ["duration=4", "controller.implementation=reference"] + SHORT + TIGHT)
    result = run_scenario(scenario, progress=False, sinks=(McapSink(tmp_path / "run.mcap"),))
    found = logged_filter_episodes(read_log(tmp_path / "run.mcap").agent_signals)
    episodes = result.metrics["safety_filter"]["episodes"]
    assert found and {e["agent"] for e in found} <= {e["agent"] for e in episodes}
    for e in found:  # every logged episode lies inside one of the run's (to a record period)
        assert any(r["agent"] == e["agent"] and r["start_s"] - 0.01 <= e["time_s"] and e["end_s"] <= r["end_s"] + 0.02
                   for r in episodes), e
    assert logged_filter_episodes({"agent1": {"time_s": [0.0, 0.01], "u_commanded_v": [1.0, 2.0]}}) == []
    split = logged_filter_episodes({"a": {"time_s": [0.0, 0.01, 0.02, 0.5, 0.51], "u_commanded_v": [0, 1, 1, 1, 1],
                                         "u_filtered_v": [0, 0, 0, 0, 1]}})
    assert [(e["time_s"], e["end_s"]) for e in split] == [(0.01, 0.03), (0.5, 0.51)]
