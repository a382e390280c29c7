"""Physics checks of the true plant (mjbench.platform.builder) against closed forms.

Every test compares what MuJoCo simulates with a number computed independently of
MuJoCo: the design model's eigenvalues (eq. 2.22-2.24), the first-order cart
response, the LuGre / Stribeck steady state, the cable's spring-damper-dry-drag law,
the track geometry. Forces are applied to the slide dof with ``qfrc_applied``.
"""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from mjbench.platform.builder import build_plant
from mjbench.platform.design_model import design_model
from mjbench.platform.parameters import CART_ENCODER_M_PER_COUNT
from mjbench.scenario import Scenario, load_scenario, load_scenario_text
from mjbench.scenario.parts import plant_parts

REPO = Path(__file__).resolve().parents[1]
NO_CABLE = "cable: {stiffness_n_per_m: 0.0, damping_n_s_per_m: 0.0, dry_friction_n: 0.0}"
NO_FRICTION = "friction: {coulomb_n: 0.0, static_n: 0.0}"


def bare_cart(uncertainty: str | None = None, *, position_m: float = 0.0, track_length_m: float = 1.02,
              extra: str = "", motor: str = "{}"):
    """A plant with one bare cart ``a``; ``uncertainty`` None gives the nominal plant."""
    text = f"""
{extra}
platform:
  track_length_m: {track_length_m}
  motor: {motor}
  carts: [{{name: a, position_m: {position_m}, pendulum: none}}]
"""
    if uncertainty is not None:
        text += "uncertainty:\n" + "".join(f"  {line}\n" for line in uncertainty.strip().splitlines())
    scenario = load_scenario_text(text)
    if uncertainty is None:
        scenario = scenario.nominal()
    plant = build_plant(plant_parts(scenario))
    return scenario, plant, plant.carts[0]


def electrical(scenario):
    """(J_eq, B_e, b_u) of the bare cart, from parameters.py (independent of MuJoCo)."""
    motor = scenario.platform.motor.parameters()
    cart = scenario.platform.carts[0].cart_parameters()
    j_eq = cart.mass_kg + motor.reflected_inertia_kg
    b_e = cart.viscous_damping_n_s_per_m + motor.back_emf_damping_n_s_per_m
    return j_eq, b_e, motor.force_per_volt_n


def stribeck(v: float, f_c: float, f_s: float, v_s: float) -> float:
    return math.copysign(f_c + (f_s - f_c) * math.exp(-((v / v_s) ** 2)), v)


def run(model, data, steps: int, force_dof: int | None = None, force: float = 0.0):
    """Step ``steps`` times with a constant applied generalized force; return (t, x, v) arrays."""
    if force_dof is not None:
        data.qfrc_applied[force_dof] = force
    t = np.empty(steps)
    x = np.empty(steps)
    v = np.empty(steps)
    for i in range(steps):
        mujoco.mj_step(model, data)
        t[i] = data.time
        x[i] = data.qpos[0]
        v[i] = data.qvel[0]
    return t, x, v


# --------------------------------------------------------------------------------------
# 1. the uncontrolled pendulum falls at the rate of the design model's unstable eigenvalue


@pytest.mark.parametrize("pendulum", ["long", "medium"])
def test_pendulum_falls_at_design_model_unstable_eigenvalue(pendulum):
    scenario = load_scenario_text(
        f"platform: {{carts: [{{name: a, position_m: 0.0, pendulum: {pendulum}, initial_angle_rad: 1.0e-3}}]}}"
    ).nominal()
    plant = build_plant(plant_parts(scenario))
    model, cart = plant.model, plant.carts[0]
    data = plant.make_data()
    config = scenario.platform.carts[0]
    lam = design_model(
        config.cart_parameters(),
        scenario.platform.motor.parameters(),
        config.pendulum_parameters(),
        gravity_m_s2=scenario.physics.gravity_m_s2,
    ).unstable_eigenvalue()
    assert lam is not None and lam > 1.0

    times, angles = [], []
    for _ in range(5000):
        mujoco.mj_step(model, data)
        angles.append(data.qpos[cart.hinge_qpos])
        times.append(data.time)
        if abs(angles[-1]) > 0.05:
            break
    times, angles = np.array(times), np.array(angles)
    assert abs(angles[-1]) > 0.05, "the upright pendulum did not fall"
    # theta > 0 tilts towards -x; it must fall on the side of its initial tilt
    assert np.all(angles[-10:] > 0)
    # fit log|theta| where the unstable mode dominates and the motion is still linear
    window = (np.abs(angles) > 1e-2) & (np.abs(angles) < 0.05)
    assert window.sum() > 100
    growth = np.polyfit(times[window], np.log(np.abs(angles[window])), 1)[0]
    assert growth == pytest.approx(lam, rel=0.01), f"growth {growth:.4f} 1/s vs eigenvalue {lam:.4f} 1/s"


# --------------------------------------------------------------------------------------
# 2. bare cart under constant voltage: terminal speed b_u V / B_e, time constant J_eq / B_e


@pytest.mark.parametrize(
    "motor",
    ["{}", "{gearbox_efficiency: 0.9, motor_efficiency: 0.69}"],
    ids=["table2.3", "with_efficiencies"],
)
@pytest.mark.parametrize("volts", [1.0, -2.0])
def test_bare_cart_terminal_speed_and_time_constant(volts, motor):
    scenario, plant, cart = bare_cart(motor=motor)
    model = plant.model
    j_eq, b_e, b_u = electrical(scenario)
    v_inf = b_u * volts / b_e
    tau = j_eq / b_e
    data = plant.make_data()
    data.ctrl[cart.actuator] = volts
    t, x, v = run(model, data, int(round(20 * tau / model.opt.timestep)))
    assert abs(x).max() < 0.5 * scenario.platform.track_length_m - 0.05, "hit an end stop"
    assert data.ncon == 0
    assert v[-1] == pytest.approx(v_inf, rel=1e-4)

    # v(t) = v_inf (1 - exp(-t / tau)): fit log(1 - v / v_inf)
    residual = 1.0 - v / v_inf
    window = (residual > 1e-3) & (residual < 0.9)
    tau_measured = -1.0 / np.polyfit(t[window], np.log(residual[window]), 1)[0]
    assert tau_measured == pytest.approx(tau, rel=0.02)
    # implicitfast treats the (viscous + back-EMF) damping implicitly: per step
    # v_{k+1} - v_inf = (v_k - v_inf) J / (J + h B), i.e. tau_h = h / ln(1 + h B / J)
    h = model.opt.timestep
    assert tau_measured == pytest.approx(h / math.log1p(h * b_e / j_eq), rel=1e-3)


# --------------------------------------------------------------------------------------
# 3. static friction (LuGre): a force between Coulomb and static keeps the cart put


FRICTION = f"""
friction: {{coulomb_n: 1.0, static_n: 1.4, stribeck_velocity_m_s: 0.01, bristle_stiffness_n_per_m: 1.0e5}}
{NO_CABLE}
"""


def lugre_rest_displacement(force, j_eq, b_e, friction, t_end=0.3):
    """The textbook LuGre cart (Canudas de Wit et al. 1995) under a force step, integrated by scipy.

    z' = v - sigma0 |v| z / g(v), sigma0 g(v) = F_c + (F_s - F_c) exp(-(v/v_s)^2),
    F_friction = sigma0 z + sigma1 z', J_eq v' = F - B_e v - F_friction.
    """
    s0, s1 = friction.bristle_stiffness_n_per_m, friction.bristle_damping
    f_c, f_s, v_s = friction.coulomb_n, friction.static_n, friction.stribeck_velocity_m_s

    def rhs(_t, y):
        _x, v, z = y
        g = f_c + (f_s - f_c) * math.exp(-((v / v_s) ** 2))
        zdot = v - s0 * abs(v) * z / g
        return [v, (force - b_e * v - s0 * z - s1 * zdot) / j_eq, zdot]

    sol = solve_ivp(rhs, (0.0, t_end), [0.0, 0.0, 0.0], method="LSODA", rtol=1e-10, atol=1e-14, max_step=1e-4)
    assert sol.success
    return sol.y[0, -1]


def test_static_friction_holds_between_coulomb_and_static():
    scenario, plant, cart = bare_cart(FRICTION)
    model = plant.model
    friction = scenario.uncertainty.friction
    gear = scenario.platform.motor.parameters().transmission_rad_per_m
    s0, f_s = friction.bristle_stiffness_n_per_m, friction.static_n
    assert cart.friction_act is not None and cart.cable_tendon is None
    force = 1.2
    assert friction.coulomb_n < force < f_s

    data = plant.make_data()
    steps_per_s = int(round(1.0 / model.opt.timestep))
    _, x, v = run(model, data, 2 * steps_per_s, cart.slide_dof, force)
    # true sticking: no creep at all between t = 1 s and t = 2 s, no velocity
    assert abs(x[-1] - x[steps_per_s - 1]) < 1e-12
    assert abs(v[-1]) < 1e-12
    # force balance at rest: the bristles carry the whole force, sigma0 z = F
    bristle_m = data.act[cart.friction_act] / gear
    assert bristle_m == pytest.approx(force / s0, rel=1e-6)
    # The rest displacement is more than the bristle deflection F / sigma0: LuGre slides
    # while the bristles load (z' = v - sigma0 |v| z / g(v) < v). For slow monotonic
    # loading dz/dx = 1 - sigma0 z / g >= 1 - sigma0 z / F_s, which gives the lower bound
    # x >= (F_s / sigma0) ln(F_s / (F_s - F)): 27.2 um at 1.2 N, 1.2 encoder counts. So no
    # LuGre cart with these parameters rests within one encoder count of its start here.
    x_quasi_static = (f_s / s0) * math.log(f_s / (f_s - force))
    assert x_quasi_static > CART_ENCODER_M_PER_COUNT > force / s0
    assert x[-1] >= x_quasi_static
    # the continuous-time LuGre cart (independent ODE) rests at 28.9 um; the 1 ms step
    # (bristle mode ~800 1/s) adds ~16 %
    j_eq, b_e, _ = electrical(scenario)
    x_continuous = lugre_rest_displacement(force, j_eq, b_e, friction)
    assert x[-1] == pytest.approx(x_continuous, rel=0.20)
    assert x[-1] < 2 * CART_ENCODER_M_PER_COUNT

    # well below Coulomb the rest displacement is inside one encoder count
    data = plant.make_data()
    _, x_low, v_low = run(model, data, steps_per_s, cart.slide_dof, 0.5)
    assert 0.5 / s0 < x_low[-1] < CART_ENCODER_M_PER_COUNT and abs(v_low[-1]) < 1e-12

    # above static friction it breaks away and slides at F = B_e v + F_friction(v)
    slide_force = 1.6
    data = plant.make_data()
    _, x_slide, v_slide = run(model, data, 2 * steps_per_s, cart.slide_dof, slide_force)
    v_expected = brentq(
        lambda u: b_e * u + stribeck(u, friction.coulomb_n, f_s, friction.stribeck_velocity_m_s) - slide_force,
        1e-9,
        slide_force / b_e,
    )
    assert x_slide[-1] > 0.05
    assert v_slide[-1] == pytest.approx(v_expected, rel=5e-3)


def test_lugre_presliding_matches_textbook_lugre_at_fine_timestep():
    """With a 10 us step MuJoCo's dcmotor LuGre reproduces the independent LuGre ODE."""
    scenario, plant, cart = bare_cart(FRICTION, extra="physics: {timestep_s: 1.0e-5}")
    model = plant.model
    j_eq, b_e, _ = electrical(scenario)
    for force in (0.5, 1.2):
        data = plant.make_data()
        _, x, v = run(model, data, 30000, cart.slide_dof, force)
        expected = lugre_rest_displacement(force, j_eq, b_e, scenario.uncertainty.friction)
        assert x[-1] == pytest.approx(expected, rel=5e-3), f"F = {force} N"
        assert abs(v[-1]) < 1e-9


# --------------------------------------------------------------------------------------
# 4. the Stribeck curve of steady sliding


@pytest.mark.parametrize(
    "coulomb, static, v_s",
    [(1.0, 1.4, 0.01), (0.5, 0.8, 0.02)],
)
def test_stribeck_curve_at_steady_sliding(coulomb, static, v_s):
    uncertainty = f"""
friction: {{coulomb_n: {coulomb}, static_n: {static}, stribeck_velocity_m_s: {v_s}}}
{NO_CABLE}
"""
    scenario, plant, cart = bare_cart(uncertainty, track_length_m=20.0)
    model = plant.model
    h = model.opt.timestep
    _, b_e, _ = electrical(scenario)
    gear = scenario.platform.motor.parameters().transmission_rad_per_m
    back_emf = scenario.platform.motor.parameters().back_emf_damping_n_s_per_m
    # Below the Stribeck speed the friction curve's slope is more negative than -B_e, so a
    # constant force has no stable steady state there: hold each speed with a stiff PI
    # velocity servo acting through qfrc_applied and average its force.
    for v_ref in (0.003, 0.01, 0.02, 0.05, 0.1, -0.003, -0.05):
        data = plant.make_data()
        integral = 0.0
        forces, speeds, lugre = [], [], []
        for step in range(2000):
            error = v_ref - data.qvel[cart.slide_dof]
            integral += error * h
            force = 300.0 * error + 1.0e4 * integral
            data.qfrc_applied[cart.slide_dof] = force
            mujoco.mj_step(model, data)
            if step >= 1000:
                forces.append(force)
                speeds.append(data.qvel[cart.slide_dof])
                # the actuator's LuGre part: its force on the cart less the back-EMF damping
                lugre.append(-gear * data.actuator_force[cart.actuator] - back_emf * data.qvel[cart.slide_dof])
        v = float(np.mean(speeds))
        assert v == pytest.approx(v_ref, rel=1e-6) and np.std(speeds) < 1e-9 * abs(v_ref)
        assert abs(data.qpos[cart.slide_qpos]) < 0.5 * scenario.platform.track_length_m - 0.1
        friction = float(np.mean(forces)) - b_e * v  # force balance at steady speed
        expected = stribeck(v, coulomb, static, v_s)
        assert friction == pytest.approx(expected, rel=0.005), f"v = {v_ref} m/s"
        assert float(np.mean(lugre)) == pytest.approx(expected, rel=0.005), f"v = {v_ref} m/s"


# --------------------------------------------------------------------------------------
# 5. the cable: spring to the neutral point, viscous drag, dry drag


def cable(stiffness, damping, dry, neutral=0.1, position=0.05):
    return bare_cart(
        f"""
{NO_FRICTION}
cable: {{stiffness_n_per_m: {stiffness}, damping_n_s_per_m: {damping}, dry_friction_n: {dry}, neutral_position_m: {neutral}}}
""",
        position_m=position,
    )


def test_cable_spring_force():
    k, x_n, x0 = 0.5, 0.1, 0.05
    _, plant, cart = cable(k, 0.0, 0.0, neutral=x_n, position=x0)
    model = plant.model
    assert cart.cable_tendon is not None and cart.friction_act is None
    data = plant.make_data()
    for displacement in (-0.2, 0.0, 0.05, 0.3):
        data.qpos[cart.slide_qpos] = displacement
        data.qvel[:] = 0.0
        mujoco.mj_forward(model, data)
        assert data.ten_length[cart.cable_tendon] == pytest.approx(displacement, abs=1e-12)
        assert data.qfrc_passive[cart.slide_dof] == pytest.approx(-k * (x0 + displacement - x_n), abs=1e-12)

    # equilibrium under a known force: x = x_n + F / k (a stiff cable, so it settles quickly)
    k, force = 50.0, 1.0
    scenario, plant, cart = cable(k, 0.0, 0.0, neutral=x_n, position=x0)
    _, b_e, _ = electrical(scenario)
    data = plant.make_data()
    steps = int(round(16 * (b_e / k) / plant.model.opt.timestep))
    _, x, v = run(plant.model, data, steps, cart.slide_dof, force)
    assert x0 + x[-1] == pytest.approx(x_n + force / k, abs=1e-6)
    assert abs(v[-1]) < 1e-6


def test_cable_viscous_drag():
    b = 0.2
    scenario, plant, cart = cable(0.0, b, 0.0)
    _, b_e, b_u = electrical(scenario)
    data = plant.make_data()
    data.qvel[cart.slide_dof] = 0.1
    mujoco.mj_forward(plant.model, data)
    b_eq = scenario.platform.carts[0].viscous_damping_n_s_per_m
    assert data.qfrc_passive[cart.slide_dof] == pytest.approx(-(b_eq + b) * 0.1, rel=1e-12)

    data = plant.make_data()
    data.ctrl[cart.actuator] = 1.0
    _, _, v = run(plant.model, data, 1000)
    assert v[-1] == pytest.approx(b_u / (b_e + b), rel=1e-4)
    # distinguishable from the cable-free cart (1.6 % slower)
    assert abs(v[-1] - b_u / b_e) > 0.01 * b_u / b_e


def test_cable_dry_drag():
    dry = 0.1
    scenario, plant, cart = cable(0.0, 0.0, dry)
    _, b_e, _ = electrical(scenario)
    steps_per_s = int(round(1.0 / plant.model.opt.timestep))
    for force in (0.05, 0.09, -0.09):
        data = plant.make_data()
        _, x, v = run(plant.model, data, 2 * steps_per_s, cart.slide_dof, force)
        assert np.abs(x).max() < CART_ENCODER_M_PER_COUNT, f"F = {force} N moved it {x[-1]:.3g} m"
        assert abs(v[-1]) < 1e-5
    for force in (0.15, -0.3):
        data = plant.make_data()
        _, x, v = run(plant.model, data, steps_per_s, cart.slide_dof, force)
        assert v[-1] == pytest.approx(math.copysign(abs(force) - dry, force) / b_e, rel=5e-3)


# --------------------------------------------------------------------------------------
# 6. end stops and cart-cart contacts


def face_positions(plant, data):
    """(left face, right face) of every cart along the track (m)."""
    out = []
    for cart in plant.carts:
        centre = data.geom_xpos[cart.cart_geom][0]
        half = plant.model.geom_size[cart.cart_geom][0]
        out.append((centre - half, centre + half))
    return out


def test_cart_stops_at_end_stop():
    scenario, plant, cart = bare_cart()
    half_track = 0.5 * scenario.platform.track_length_m
    stop_half = plant.model.geom_size[plant.stop_geoms[1]][0]
    # the stop's inner face is at +track_length / 2
    assert plant.model.geom_pos[plant.stop_geoms[1]][0] - stop_half == pytest.approx(half_track)
    assert plant.model.geom_pos[plant.stop_geoms[0]][0] + stop_half == pytest.approx(-half_track)
    data = plant.make_data()
    data.ctrl[cart.actuator] = 10.0
    right = []
    for _ in range(2000):
        mujoco.mj_step(plant.model, data)
        right.append(face_positions(plant, data)[0][1])
    right = np.array(right)
    assert right.max() < half_track + 2 * stop_half, "the cart passed through the end stop"
    assert right.max() - half_track < 0.015  # transient penetration of the 1.4 m/s impact
    assert right[-1] == pytest.approx(half_track, abs=2e-3)
    assert abs(data.qvel[cart.slide_dof]) < 1e-6
    assert any({data.contact.geom[i][0], data.contact.geom[i][1]} == {cart.cart_geom, plant.stop_geoms[1]}
               for i in range(data.ncon))


def test_carts_driven_together_touch_and_do_not_pass():
    scenario = load_scenario_text(
        "platform: {carts: [{name: a, position_m: -0.2, pendulum: none}, {name: b, position_m: 0.2, pendulum: none}]}"
    ).nominal()
    plant = build_plant(plant_parts(scenario))
    a, b = plant.carts
    data = plant.make_data()
    data.ctrl[a.actuator] = 10.0
    data.ctrl[b.actuator] = -10.0
    gaps = []
    for _ in range(2000):
        mujoco.mj_step(plant.model, data)
        (_, a_right), (b_left, _) = face_positions(plant, data)
        gaps.append(b_left - a_right)
        assert data.geom_xpos[a.cart_geom][0] < data.geom_xpos[b.cart_geom][0]
    gaps = np.array(gaps)
    assert gaps.min() > -0.03  # transient overlap of the 2.9 m/s closing impact
    assert gaps[-1] == pytest.approx(0.0, abs=2e-3)
    assert abs(data.qvel[a.slide_dof]) < 1e-6 and abs(data.qvel[b.slide_dof]) < 1e-6
    # they meet in the middle (symmetric drive)
    assert data.qpos[a.slide_qpos] == pytest.approx(-data.qpos[b.slide_qpos], abs=1e-6)


# --------------------------------------------------------------------------------------
# 7. determinism


def test_default_scenario_is_bit_deterministic():
    voltages = np.random.default_rng(20190101).uniform(-10.0, 10.0, size=(2000, 3))

    def simulate():
        plant = build_plant(plant_parts(Scenario()))
        model = plant.model
        data = plant.make_data()
        assert model.nu == 3
        for u in voltages:
            data.ctrl[:] = u
            mujoco.mj_step(model, data)
        return data.time, data.qpos.copy(), data.qvel.copy(), data.act.copy(), data.qacc.copy()

    first, second = simulate(), simulate()
    assert first[0] == second[0]
    for one, two in zip(first[1:], second[1:]):
        assert one.tobytes() == two.tobytes()
    assert np.all(np.isfinite(first[1])) and np.abs(first[1]).max() > 1e-3


# --------------------------------------------------------------------------------------
# 8. shipped scenario files load and build

def _is_platform_scenario(path):
    from mjbench.scenario.yaml_io import parse_yaml

    document = parse_yaml(path.read_text())
    return (isinstance(document, dict) and document.get("kind") is None and "axes" not in document
            and "laws" not in document and "law" not in document)  # not a network scenario, a sweep, a suite
    # or a tuned.yaml of mjbench tune (suites/tuned/)


SCENARIO_FILES = sorted(p for p in (REPO / "scenarios").rglob("*.yaml") if _is_platform_scenario(p))


def test_every_shipped_scenario_is_found():
    assert len(SCENARIO_FILES) >= 17  # paper, ring, misbehaving cart, 14 adverse


@pytest.mark.parametrize("path", SCENARIO_FILES, ids=[str(p.relative_to(REPO / "scenarios")) for p in SCENARIO_FILES])
def test_scenario_file_loads_and_builds(path):
    scenario = load_scenario(path)
    plant = build_plant(plant_parts(scenario))
    assert len(plant.carts) == len(scenario.platform.carts)
    data = plant.make_data()
    for _ in range(10):
        mujoco.mj_step(plant.model, data)
    assert np.all(np.isfinite(data.qpos))
