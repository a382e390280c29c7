"""The nominal MuJoCo plant against the design model of thesis eq. 2.22-2.24.

Finite-difference linearization (mjd_transitionFD) of the --nominal plant about the
upright rest state, with Euler and a 1e-5 s timestep, so that A ~ (A_d - I) / h and
B ~ B_d / h. Every entry must agree to 0.5 % of its magnitude (entries below 1e-6
compared absolutely), which a finite-difference linearization of this kind achieves. The position rows
of MuJoCo's semi-implicit Euler map carry an O(h) term h^2 f that is removed exactly
(see ``_linearize``), so zero entries are compared at 1e-6.
"""

import mujoco
import numpy as np
import pytest

from mjbench.platform.builder import build_plant
from mjbench.platform.design_model import design_model
from mjbench.scenario import load_scenario_text
from mjbench.scenario.parts import plant_parts

STEP = 1e-5


def _linearize(plant):
    model = plant.model
    data = plant.make_data()
    n = 2 * model.nv + model.na
    A = np.zeros((n, n))
    B = np.zeros((n, model.nu))
    mujoco.mjd_transitionFD(model, data, 1e-7, True, A, B, None, None)
    h = model.opt.timestep
    nv = model.nv
    # MuJoCo's Euler is semi-implicit: v' = v + h f(q, v, u), then q' = q + h v'. Undo the
    # second line's h * (v' - v) coupling so that the position rows read [0 I] exactly.
    A[:nv] -= h * (A[nv:] - np.eye(n)[nv:])
    B[:nv] -= h * B[nv:]
    return (A - np.eye(n)) / h, B / h


def _assert_entrywise(actual, expected, what):
    for index in np.ndindex(expected.shape):
        e, a = expected[index], actual[index]
        if abs(e) < 1e-6:
            assert abs(a) < 1e-6 + 1e-9, f"{what}{index}: expected ~0, got {a}"
        else:
            assert abs(a - e) <= 0.005 * abs(e), f"{what}{index}: expected {e}, got {a} ({(a - e) / e:+.3%})"


def _single_cart(pendulum: str, motor: str = ""):
    text = f"""
physics: {{timestep_s: {STEP}, integrator: Euler}}
control: {{period_s: {STEP}}}
platform:
  {motor}
  carts: [{{name: a, position_m: 0.0, pendulum: {pendulum}}}]
"""
    return load_scenario_text(text).nominal()


@pytest.mark.parametrize("pendulum", ["long", "none", "medium"])
def test_nominal_plant_linearizes_to_design_model(pendulum):
    scenario = _single_cart(pendulum)
    plant = build_plant(plant_parts(scenario))
    cart = scenario.platform.carts[0]
    expected = design_model(cart.cart_parameters(), scenario.platform.motor.parameters(), cart.pendulum_parameters())
    A, B = _linearize(plant)
    # MuJoCo's state is [qpos, qvel] = [x, theta, xdot, thetadot]: the design model's order
    _assert_entrywise(A, expected.A, "A")
    _assert_entrywise(B, expected.B, "B")


def test_motor_efficiencies_and_unequal_constants_still_match():
    """The dcmotor mapping carries eta_g eta_m and K_t != K_m exactly (builder docstring)."""
    motor = "motor: {gearbox_efficiency: 0.9, motor_efficiency: 0.69, torque_constant_nm_per_a: 0.009, back_emf_constant_v_s_per_rad: 0.007}"
    scenario = _single_cart("medium", motor)
    plant = build_plant(plant_parts(scenario))
    cart = scenario.platform.carts[0]
    expected = design_model(cart.cart_parameters(), scenario.platform.motor.parameters(), cart.pendulum_parameters())
    A, B = _linearize(plant)
    _assert_entrywise(A, expected.A, "A")
    _assert_entrywise(B, expected.B, "B")


def test_three_cart_plant_is_block_diagonal_design_model():
    text = f"physics: {{timestep_s: {STEP}, integrator: Euler}}\ncontrol: {{period_s: {STEP}}}\n"
    scenario = load_scenario_text(text).nominal()
    plant = build_plant(plant_parts(scenario))
    A, B = _linearize(plant)
    nv = plant.model.nv
    motor = scenario.platform.motor.parameters()
    for cart_config, index in zip(scenario.platform.carts, plant.carts):
        expected = design_model(cart_config.cart_parameters(), motor, cart_config.pendulum_parameters())
        dofs = [index.slide_dof] + ([index.hinge_dof] if index.has_pendulum else [])
        rows = dofs + [nv + d for d in dofs]
        _assert_entrywise(A[np.ix_(rows, rows)], expected.A, f"{cart_config.name} A")
        _assert_entrywise(B[rows][:, [index.actuator]], expected.B, f"{cart_config.name} B")
        others = [r for r in range(2 * nv) if r not in rows]
        assert np.abs(A[np.ix_(rows, others)]).max() < 1e-6, "carts must not couple in the linearization"


def test_table_2_3_full_length_pitfall_would_fail():
    """Guard against reading Table 2.3's l_p as the centre of mass: with l_p = L the model differs."""
    from dataclasses import replace

    scenario = _single_cart("long")
    cart = scenario.platform.carts[0]
    pendulum = cart.pendulum_parameters()
    wrong = replace(pendulum, length_m=2 * pendulum.length_m)  # com_distance = L instead of L / 2
    good = design_model(cart.cart_parameters(), scenario.platform.motor.parameters(), pendulum)
    bad = design_model(cart.cart_parameters(), scenario.platform.motor.parameters(), wrong)
    assert abs(bad.A[3, 1] - good.A[3, 1]) > 0.2 * abs(good.A[3, 1])
