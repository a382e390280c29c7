"""The controller at the MuJoCo step: one dispatcher, ticks once per control period, distributed."""

import mujoco
import numpy as np
import pytest

from mjbench.control.network_setup import make_agents
from mjbench.scenario.parts import communication_graph, gain_settings, plant_parts
from mjbench.platform.builder import build_plant
from mjbench.scenario import load_scenario_text
from mjbench.sim.callbacks import control_callback
from mjbench.sim.dispatcher import AdaptationSchedule, NetworkDispatcher


def _setup(text="", mode="on"):
    scenario = load_scenario_text(text)
    plant = build_plant(plant_parts(scenario))
    dispatcher = NetworkDispatcher(
        scenario, plant, communication_graph(scenario), make_agents(plant_parts(scenario), gain_settings(scenario)), AdaptationSchedule(mode, 0.0)
    )
    data = plant.make_data()
    dispatcher.start(data)
    return scenario, plant, dispatcher, data


def test_callback_is_reset_after_an_exception_and_refuses_nesting():
    with pytest.raises(ZeroDivisionError):
        with control_callback(lambda m, d: None):
            assert mujoco.get_mjcb_control() is not None
            1 / 0
    assert mujoco.get_mjcb_control() is None
    with control_callback(lambda m, d: None):
        with pytest.raises(RuntimeError, match="already installed"):
            with control_callback(lambda m, d: None):
                pass


def _trajectory(extra_forwards: bool, substeps_text=""):
    scenario, plant, dispatcher, data = _setup("leader: {command: {kind: step, start_s: 0.0}}\n" + substeps_text)
    ticks = []
    dispatcher.on_tick = lambda d: ticks.append(d.last_tick)
    with control_callback(dispatcher):
        for _ in range(400):
            mujoco.mj_step(plant.model, data)
            if extra_forwards:  # e.g. a renderer or sensor recomputation calling mj_forward
                mujoco.mj_forward(plant.model, data)
                mujoco.mj_forward(plant.model, data)
    return data.qpos.copy(), ticks


def test_extra_mj_forward_calls_do_not_advance_the_controller():
    plain, ticks = _trajectory(False)
    noisy, noisy_ticks = _trajectory(True)
    assert np.array_equal(plain, noisy)
    # one tick per step at 1 ms; the extra forwards at the next time only pre-empt it
    assert ticks == list(range(400)) and noisy_ticks[:400] == list(range(400))


def test_control_period_of_several_physics_steps_holds_the_voltage():
    text = "physics: {timestep_s: 0.0005}\ncontrol: {period_s: 0.002}\nleader: {command: {kind: step, start_s: 0.0}}"
    scenario, plant, dispatcher, data = _setup(text)
    voltages = []
    with control_callback(dispatcher):
        for _ in range(40):
            mujoco.mj_step(plant.model, data)
            voltages.append(data.ctrl.copy())
    voltages = np.array(voltages)
    assert dispatcher.last_tick == 9  # 40 steps of 0.5 ms = 10 ticks of 2 ms (0..9)
    for k in range(10):  # constant within each group of 4 physics steps
        block = voltages[4 * k : 4 * k + 4]
        assert np.all(block == block[0])


def _tick_once(dispatcher, data):
    dispatcher.tick(data, 0.0)
    return [
        (agent.z, agent.xr.copy(), agent.zr, agent.W_hat.copy(), float(u))
        for agent, u in zip(dispatcher.agents, data.ctrl[dispatcher.actuators])
    ]


def test_an_agent_uses_only_its_own_measurements_and_its_in_neighbours_messages():
    """Chain leader -> agent1 -> agent2 -> agent3: perturbing agent3's cart (not a neighbour
    of agent1 or agent2) changes nothing of theirs; perturbing agent1's *message* (y_r1)
    reaches agent2 (its out-neighbour) after one tick but not agent3 (two hops away)."""
    def warmed_up():  # deterministic: every call gives the same dispatcher and plant state
        scenario, plant, dispatcher, data = _setup("leader: {command: {kind: constant, amplitude_m: 0.05}}")
        with control_callback(dispatcher):
            for _ in range(200):
                mujoco.mj_step(plant.model, data)
        return plant, dispatcher, data

    plant, dispatcher, data = warmed_up()
    base = _tick_once(dispatcher, data)

    plant, dispatcher, moved = warmed_up()
    agent3 = plant.cart("agent3")
    moved.qpos[agent3.slide_qpos] += 0.01
    moved.qpos[agent3.hinge_qpos] += 0.02
    perturbed = _tick_once(dispatcher, moved)
    for k in (0, 1):  # agent1, agent2: bit-identical states and voltage
        for a, b in zip(base[k], perturbed[k]):
            assert np.array_equal(a, b)
    assert perturbed[2][4] != base[2][4]  # agent3's own voltage does change

    plant, d, data = warmed_up()
    d.messages[0] = d.messages[0] + 0.01  # agent1's message y_r1, in flight to its out-neighbours
    changed = _tick_once(d, data)
    assert changed[1][0] != base[1][0]  # agent2's integrator z saw y_r1
    for a, b in zip(base[2], changed[2]):  # agent3 not yet
        assert np.array_equal(a, b)


def test_leader_output_reaches_only_leader_connected_agents():
    scenario, plant, dispatcher, data = _setup()
    assert dispatcher.leader_gains == [1, 0, 0]
    calls = []
    original = type(dispatcher.agents[1].agent).control

    def spy(self, x, neighbours, y0, weights, k_i, on):
        calls.append((y0, k_i))
        return original(self, x, neighbours, y0, weights, k_i, on)

    type(dispatcher.agents[1].agent).control = spy
    try:
        dispatcher.tick(data, 0.0)
    finally:
        type(dispatcher.agents[1].agent).control = original
    assert calls == [(0.0, 1), (None, 0), (None, 0)]  # y0 = 0 at t = 0, only for agent1


def test_adaptation_schedule_freezes_weights_until_the_switch():
    schedule = AdaptationSchedule("switch", 0.5)
    assert not schedule.is_on(0.499) and schedule.is_on(0.5)
    assert not AdaptationSchedule("off").is_on(1e9) and AdaptationSchedule("on").is_on(0.0)
    scenario = load_scenario_text("leader: {command: {kind: step, start_s: 0.0}}")
    plant = build_plant(plant_parts(scenario))
    dispatcher = NetworkDispatcher(
        scenario, plant, communication_graph(scenario), make_agents(plant_parts(scenario), gain_settings(scenario)), AdaptationSchedule("switch", 0.5)
    )
    data = plant.make_data()
    dispatcher.start(data)
    norms = []
    with control_callback(dispatcher):
        for _ in range(1000):
            mujoco.mj_step(plant.model, data)
            norms.append(np.linalg.norm(dispatcher.agents[0].W_hat))
    assert max(norms[:500]) == 0.0
    assert norms[-1] > 0.0
