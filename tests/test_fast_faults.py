"""Faults in the compiled controller (mjbench/fast/faults.py, kernel.c): every fault kind,
alone and combined, gives the reference's trajectory, events and metrics bit for bit, in a
single run, across a state save/restore, and in a monitored mujoco.batch."""

import mujoco
import numpy as np
import pytest
from fast_path import fast_path_or_skip

fast_path_or_skip("the compiled controller needs a C compiler")

from mjbench.batch import MonteCarlo  # noqa: E402
from mjbench.scenario import load_scenario  # noqa: E402
from mjbench.runner import run_scenario  # noqa: E402
from mjbench.scenario.parts import gain_settings, plant_parts  # noqa: E402

SHORT = ["duration=4", "analysis.window_start_s=0.5", "leader.command.start_s=0.2",
         "leader.command.half_period_s=1.0", "adaptation.mode=switch", "adaptation.switch_time_s=0.3"]
WINDOW = "start_s: 0.8, end_s: 2.6"
FAULTS = {
    "sensor_bias": f"{{kind: sensor_bias, agent: agent1, channel: angle, value: 0.01, {WINDOW}}}",
    "sensor_drift": f"{{kind: sensor_drift, agent: agent3, channel: position, rate_per_s: 0.02, {WINDOW}}}",
    "sensor_noise": f"{{kind: sensor_noise, agent: agent1, channel: angle, std: 0.002, {WINDOW}}}",
    "sensor_stuck": f"{{kind: sensor_stuck, agent: agent3, channel: angle, {WINDOW}}}",
    "sensor_dropout": f"{{kind: sensor_dropout, agent: agent2, channel: position, probability: 0.5, {WINDOW}}}",
    "actuator_bias": f"{{kind: actuator_bias, agent: agent2, volts: 1.5, {WINDOW}}}",
    "actuator_gain": f"{{kind: actuator_gain, agent: agent1, gain: 0.3, {WINDOW}}}",
    # 1 V: agent 1's |u| in the window peaks at 1.47 V (90th percentile 1.04 V) on the default
    # 2nd-order 10 Hz velocity filter, so a 2 V cap would never act
    "actuator_saturation": f"{{kind: actuator_saturation, agent: agent1, limit_v: 1.0, {WINDOW}}}",
    "actuator_deadzone": f"{{kind: actuator_deadzone, agent: agent3, width_v: 1.0, {WINDOW}}}",
    "false_reference": f"{{kind: false_reference, agent: agent1, offset_m: 0.05, {WINDOW}}}",
    "false_reference_value": f"{{kind: false_reference, agent: agent2, value_m: -0.03, {WINDOW}}}",
    "link_delay": f"{{kind: link_delay, sender: agent1, receiver: agent2, delay_s: 0.05, {WINDOW}}}",
    "link_cut": f"{{kind: link_cut, sender: agent2, receiver: agent3, {WINDOW}}}",
    "link_loss": f"{{kind: link_loss, sender: leader, receiver: agent1, probability: 0.7, {WINDOW}}}",
}
# several on one channel, one actuator and one link, overlapping windows, a fault without an end
COMBINED = ("[{kind: sensor_noise, agent: agent1, channel: angle, std: 0.001, start_s: 0.5},"
            " {kind: sensor_stuck, agent: agent1, channel: angle, start_s: 1.0, end_s: 1.5},"
            " {kind: sensor_dropout, agent: agent1, channel: angle, probability: 0.3, start_s: 1.2, end_s: 3.0},"
            " {kind: actuator_gain, agent: agent3, gain: 0.5, start_s: 0.6},"
            " {kind: actuator_deadzone, agent: agent3, width_v: 0.5, start_s: 0.9, end_s: 2.0},"
            " {kind: link_delay, sender: agent1, receiver: agent2, delay_s: 0.02, start_s: 0.5},"
            " {kind: link_delay, sender: agent1, receiver: agent2, delay_s: 0.1, start_s: 1.5, end_s: 2.5},"
            " {kind: link_loss, sender: agent1, receiver: agent2, probability: 0.5, start_s: 1.0, end_s: 3.5},"
            " {kind: false_reference, agent: agent1, offset_m: 0.02, start_s: 2.0, end_s: 3.0}]")
# A stuck angle encoder drops agent 3's pendulum (the limit at 1.86 s, the stop at 2.47 s); from
# 2.6 s the reference law's weight update runs at its cap of 1000 sub-steps a tick, 20 ms of
# Python a tick (the 4 s run took 30 s, 2.6 s of it 1.3 s). Its run ends at 3.0 s: the whole
# fault window and 400 ticks at the cap after it, compared bit for bit (8 s).
DURATION = {"sensor_stuck": 3.0}
SERIES = ("time_s", "output_m", "reference_output_m", "leader_output_m", "command_m", "angle_rad",
          "voltage_v", "weight_norm", "adaptation_on")


def _scenario(faults: str, extra=(), implementation="fast"):
    return load_scenario("scenarios/paper.yaml", SHORT + [f"faults={faults}", f"controller.implementation={implementation}",
                                                         *extra])


def _same_run(a, b):
    for name in SERIES:
        assert np.array_equal(getattr(a.series, name), getattr(b.series, name), equal_nan=True), name
    assert [e.to_dict() for e in a.events] == [e.to_dict() for e in b.events]
    assert a.metrics == b.metrics


@pytest.fixture(scope="module")
def clean_runs():
    """{duration: the fault-free run of SHORT over that many seconds} (one run per duration for all kinds)."""
    return {duration: run_scenario(load_scenario("scenarios/paper.yaml", SHORT + [f"duration={duration}"]), progress=False)
            for duration in {4.0, *DURATION.values()}}


@pytest.mark.parametrize("kind", sorted(FAULTS))
def test_each_fault_kind_matches_the_reference_bit_for_bit(kind, clean_runs):
    faults = f"[{FAULTS[kind]}]"
    duration = DURATION.get(kind, 4.0)
    extra = [f"duration={duration}"]
    ref = run_scenario(_scenario(faults, extra, implementation="reference"), progress=False)
    got = run_scenario(_scenario(faults, extra), progress=False)
    assert got.implementation == "fast" and ref.implementation == "reference"
    assert got.ended["state"] == "completed" and got.ended["time_s"] == pytest.approx(duration)
    _same_run(ref, got)
    kinds = [(e.kind, round(e.time_s, 9)) for e in got.events if e.kind.startswith("fault_")]
    assert kinds == [("fault_start", 0.8), ("fault_end", 2.6)]
    clean = clean_runs[duration]
    assert not np.array_equal(clean.series.voltage_v, got.series.voltage_v)  # the fault did something


# with the encoders agent 1's pendulum falls at 1.39 s and the reference law's weight update runs
# near its sub-step cap to the end (28-36 s): slow, so that -n 2 starts it early
@pytest.mark.parametrize("ideal", [pytest.param(False, marks=pytest.mark.slow), True])
def test_combined_faults_match_the_reference(ideal):
    extra = ["sensors.ideal=true"] if ideal else []
    ref = run_scenario(_scenario(COMBINED, extra, implementation="reference"), progress=False)
    got = run_scenario(_scenario(COMBINED, extra), progress=False)
    _same_run(ref, got)
    assert sum(e.kind == "fault_start" for e in got.events) == 9


def test_auto_takes_the_compiled_controller_for_faults():
    got = run_scenario(_scenario(f"[{FAULTS['sensor_noise']}]", implementation="auto"), progress=False)
    assert got.implementation == "fast"


def _pre_drawn(fault_struct) -> np.ndarray:
    """The numbers a FaultStruct points at (mjbench/fast/faults.py fault_tables)."""
    import ctypes

    if not fault_struct.ndraws:
        return np.empty(0)
    return np.ctypeslib.as_array((ctypes.c_double * fault_struct.ndraws).from_address(fault_struct.draws)).copy()


def test_pre_drawn_numbers_are_the_reference_injectors_draws_tick_by_tick():
    """fault_tables draws each random fault's numbers before the run: one per tick the fault is
    active (window [0.8, 2.6) s: exactly 1.8 s / T of them), and they are the numbers the
    reference FaultInjector draws as it goes, in order: the noise it adds, the ticks a dropout
    holds the reading (draw < p) and the ticks a lossy link holds the last message."""
    from mjbench.adverse.faults import FaultInjector
    from mjbench.fast.faults import fault_tables

    kinds = ("actuator_bias", "sensor_noise", "sensor_dropout", "link_loss")  # a fault that draws nothing first
    scenario = _scenario("[" + ", ".join(FAULTS[k] for k in kinds) + "]", ["seed=11"])
    names = ("agent1", "agent2", "agent3")
    channels = {"agent1": {"position": 0, "angle": 1}, "agent2": {"position": 2}, "agent3": {"position": 3, "angle": 4}}
    period = scenario.control.period_s
    tables = fault_tables(scenario, names, [[], [0], [1]], channels, period, 0)
    active = int(round(1.8 / period))
    assert [tables.faults[k].ndraws for k in range(4)] == [0, active, active, active]
    noise, dropout, loss = (_pre_drawn(tables.faults[k]) for k in (1, 2, 3))

    injector = FaultInjector(scenario.faults, names, channels, period, scenario.seed)
    added, held, kept = [], [], []
    previous_reading = previous_message = None
    for tick in range(int(round(scenario.duration / period))):
        t = tick * period
        injector.begin_tick(t)
        readings = np.array([0.0, 0.0, 1.0 + tick, 0.0, 0.0])  # agent2's position changes every tick
        out = injector.corrupt_readings(t, readings)
        message = injector.deliver(t, "leader", "agent1", 1.0 + tick)
        if 0.8 - 1e-12 <= t < 2.6 - 1e-12:
            added.append(out[1])  # agent1's angle reads 0: what it shows is the noise itself
            held.append(out[2] == previous_reading)
            kept.append(message == previous_message)
        else:
            assert out[1] == 0.0 and out[2] == 1.0 + tick and message == 1.0 + tick
        previous_reading, previous_message = out[2], message
    assert len(added) == active
    assert np.array_equal(noise, added)  # bit for bit
    assert noise.std() == pytest.approx(0.002, rel=0.1) and abs(noise.mean()) < 4 * 0.002 / np.sqrt(active)
    assert np.array_equal(dropout < 0.5, held) and np.array_equal(loss < 0.7, kept)
    assert 0.4 < np.mean(held) < 0.6 and 0.6 < np.mean(kept) < 0.8


def test_state_restore_rewinds_the_faults_too():
    """The fault state (random numbers used, held readings, link history) is in userdata:
    restoring a saved state and stepping again repeats the same noisy, lossy trajectory."""
    from mjbench.control.network_setup import make_agents
    from mjbench.scenario.parts import communication_graph
    from mjbench.fast import plant_with_userdata
    from mjbench.fast.dispatcher import FastNetworkDispatcher
    from mjbench.platform.builder import build_plant
    from mjbench.sim.callbacks import control_callback
    from mjbench.sim.dispatcher import AdaptationSchedule

    scenario = _scenario(COMBINED)
    graph = communication_graph(scenario)
    agents = make_agents(plant_parts(scenario), gain_settings(scenario))
    probe = FastNetworkDispatcher(scenario, build_plant(plant_parts(scenario)), graph, agents, AdaptationSchedule("on"))
    plant = plant_with_userdata(build_plant(plant_parts(scenario)), probe.state_size)
    del probe
    dispatcher = FastNetworkDispatcher(scenario, plant, graph, agents, AdaptationSchedule("on"))
    data = plant.make_data()
    dispatcher.start(data)
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    with control_callback(dispatcher):
        mujoco.mj_step(plant.model, data, 1200)  # inside the fault windows
        saved = np.empty(mujoco.mj_stateSize(plant.model, spec))
        mujoco.mj_getState(plant.model, data, saved, spec)
        mujoco.mj_step(plant.model, data, 1500)
        first = (data.qpos.copy(), dispatcher.state.copy())
        mujoco.mj_setState(plant.model, data, saved, spec)
        mujoco.mj_step(plant.model, data, 1500)
    assert dispatcher.state_in_userdata
    assert np.array_equal(data.qpos, first[0]) and np.array_equal(dispatcher.state, first[1])


def test_monitored_batch_with_faults_equals_single_runs():
    scenarios = [_scenario(COMBINED), _scenario(f"[{FAULTS['link_loss']}]", ["seed=5"]),
                 _scenario(f"[{FAULTS['actuator_bias']}]"), _scenario("[]")]
    batched = MonteCarlo(scenarios, nthread=2).run_monitored()
    for scenario, got in zip(scenarios, batched):
        ref = run_scenario(scenario, progress=False)
        for name in SERIES:
            assert np.array_equal(getattr(ref.series, name), getattr(got.series, name), equal_nan=True), name
        assert [e.to_dict() for e in got.events] == [e.to_dict() for e in ref.events]
        assert got.metrics == ref.metrics
