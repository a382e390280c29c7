"""The CBF safety filter in the compiled controller (kernel.c ``safety_filter``,
mjbench/fast/dispatcher.py KernelSafetyFilter): the same trajectory, the same
``safety_filter_active`` events and the same metrics.json ``safety_filter`` report as the
reference filter (mjbench/safety/cbf.py) bit for bit, on runs where it acts a lot (end stops on
both sides, spacing to both neighbours, squeezed carts, a bare cart and two pendulum carts), with
a frozen encoder, on a run the watch stops mid-way, and across a state save/restore; range-sensor
noise (numpy's generator) is refused by ``fast`` and sends ``auto`` to the reference."""

import mujoco
import numpy as np
import pytest
from fast_path import fast_path_or_skip

fast_path_or_skip("the compiled controller needs a C compiler")

from mjbench.errors import MjbenchInputError  # noqa: E402
from mjbench.runner import run_scenario  # noqa: E402
from mjbench.scenario import load_scenario  # noqa: E402

# carts at -0.3, 0, 0.3 (0.1 m bodies, 1.02 m track): a 0.15 m end margin leaves the outer carts
# 1 cm of room, a 0.19 m spacing the pairs 1 cm; the square command pushes them into both
FILTER = ["duration=4", "analysis.window_start_s=1", "leader.command.start_s=0.5", "leader.command.half_period_s=1",
          "safety.filter.kind=cbf", "safety.filter.end_margin_m=0.15", "safety.filter.spacing_m=0.19",
          "safety.filter.range_sensor={}"]
SERIES = ("time_s", "output_m", "reference_output_m", "leader_output_m", "angle_rad", "voltage_v", "weight_norm")
STUCK = "faults=[{kind: sensor_stuck, agent: agent3, channel: position, start_s: 1.0, end_s: 2.5}]"
CASES = {
    # alpha = 1/s: episodes that end and start again, on every constraint but squeezed
    "many_episodes": ("scenarios/paper.yaml", ["safety.filter.class_k_gain_per_s=1"]),
    # the default alpha: agents 2 and 3 squeezed between their neighbours (lo > hi)
    "squeezed": ("scenarios/paper.yaml", []),
    # agent 3's position encoder frozen from 1 s to 2.5 s: its end stop blind, then a jump
    "stuck_encoder": ("scenarios/adverse/sensor_stuck.yaml", ["safety.filter.class_k_gain_per_s=1", STUCK]),
    # the watch stops the run at 1.44 s (a pendulum past 0.02 rad), inside an open episode
    "stopped": ("scenarios/paper.yaml", ["safety.filter.class_k_gain_per_s=1", "safety.on_failure=stop",
                                          "safety.pendulum_limit_rad=0.02"]),
}


def _scenario(path: str, extra: list, implementation: str):
    return load_scenario(path, FILTER + extra + [f"controller.implementation={implementation}"])


def _filter_events(result):
    return [e for e in result.events if e.kind == "safety_filter_active"]


@pytest.fixture(scope="module", params=sorted(CASES))
def pair(request):
    path, extra = CASES[request.param]
    fast = run_scenario(_scenario(path, extra, "fast"), progress=False)
    reference = run_scenario(_scenario(path, extra, "reference"), progress=False)
    return request.param, fast, reference


def test_fast_filter_equals_the_reference_bit_for_bit(pair):
    case, fast, reference = pair
    assert fast.implementation == "fast" and reference.implementation == "reference"
    for name in SERIES:
        assert np.array_equal(getattr(fast.series, name), getattr(reference.series, name), equal_nan=True), name
    assert fast.metrics["safety_filter"] == reference.metrics["safety_filter"]
    assert _filter_events(fast) == _filter_events(reference)
    assert [e.to_dict() for e in fast.events] == [e.to_dict() for e in reference.events]
    assert fast.metrics == reference.metrics
    assert fast.ended == reference.ended


def test_the_filter_acts_in_these_cases(pair):
    """The comparison means something: the filter acts often, on several constraints."""
    case, _, reference = pair
    report = reference.metrics["safety_filter"]
    constraints = {e["constraint"] for e in report["episodes"]}
    assert report["interventions_time_s"] > 0.1
    assert len(_filter_events(reference)) == report["interventions_episodes"]
    if case == "many_episodes":
        assert report["interventions_episodes"] >= 6
        assert {"right_stop", "left_stop"} <= constraints and any(c.startswith("spacing to") for c in constraints)
        assert report["agents"]["agent2"]["interventions_episodes"] >= 3  # episodes closed and reopened
    elif case == "squeezed":
        assert {"right_stop", "spacing to agent1", "spacing to agent2"} <= constraints
        assert report["agents"]["agent2"]["infeasible_time_s"] > 0.1
    elif case == "stuck_encoder":
        assert report["interventions_episodes"] >= 3 and {"right_stop", "left_stop"} <= constraints
        assert any(e.kind == "fault_start" for e in reference.events)
    else:
        assert reference.ended["state"] == "stopped" and reference.ended["time_s"] < 2.0
        assert report["interventions_episodes"] >= 1


def test_noise_on_the_range_sensor_is_refused_by_fast_and_auto_takes_the_reference():
    noisy = ["safety.filter.range_sensor={noise_std_m: 0.001}", "duration=0.05", "analysis.window_start_s=0"]
    with pytest.raises(MjbenchInputError, match="noise_std_m"):
        run_scenario(_scenario("scenarios/paper.yaml", noisy, "fast"), progress=False)
    assert run_scenario(_scenario("scenarios/paper.yaml", noisy, "auto"), progress=False).implementation == "reference"
    quiet = run_scenario(_scenario("scenarios/paper.yaml", ["duration=0.05", "analysis.window_start_s=0"], "auto"), progress=False)
    assert quiet.implementation == "fast"
    assert quiet.metrics["safety_filter"]["kind"] == "cbf"


def test_the_cli_exits_2_on_fast_with_range_noise(tmp_path, capsys):
    from mjbench.cli import main

    sets = FILTER + ["safety.filter.range_sensor={noise_std_m: 0.001}", "duration=0.05", "analysis.window_start_s=0",
                     "controller.implementation=fast"]
    argv = ["run", "paper", "--out", str(tmp_path / "out")]
    for item in sets:
        argv += ["--set", item]
    assert main(argv) == 2
    assert "noise_std_m" in capsys.readouterr().err


def test_state_restore_rewinds_the_filter_too():
    """The filter's counters, rate filters, open episodes and episode records are in userdata:
    restoring a saved state and stepping again gives the same events and report as going on."""
    from mjbench.fast import plant_with_userdata
    from mjbench.fast.dispatcher import FastNetworkDispatcher
    from mjbench.fast.laws import kernel_agents
    from mjbench.laws.build import make_laws
    from mjbench.platform.builder import build_plant
    from mjbench.scenario.parts import communication_graph, plant_parts
    from mjbench.sim.callbacks import control_callback
    from mjbench.sim.dispatcher import AdaptationSchedule

    scenario = _scenario("scenarios/paper.yaml", ["safety.filter.class_k_gain_per_s=1"], "fast")
    graph = communication_graph(scenario)
    schedule = AdaptationSchedule(scenario.adaptation.mode, scenario.adaptation.switch_time_s)
    agents = kernel_agents(make_laws(scenario))[0]
    probe = FastNetworkDispatcher(scenario, build_plant(plant_parts(scenario)), graph, agents, schedule)
    plant = plant_with_userdata(build_plant(plant_parts(scenario)), probe.state_size)
    del probe
    dispatcher = FastNetworkDispatcher(scenario, plant, graph, agents, schedule)
    data = plant.make_data()
    dispatcher.start(data)
    chosen = dispatcher.safety_filter
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    with control_callback(dispatcher):
        mujoco.mj_step(plant.model, data, 2000)  # after agent 3's and agent 1's first episodes
        before = list(chosen.events)
        saved = np.empty(mujoco.mj_stateSize(plant.model, spec))
        mujoco.mj_getState(plant.model, data, saved, spec)
        mujoco.mj_step(plant.model, data, 2000)
        first = (list(chosen.events), chosen.report(), data.qpos.copy())
        mujoco.mj_setState(plant.model, data, saved, spec)
        assert chosen.events == before  # the records after the saved state are dropped
        mujoco.mj_step(plant.model, data, 2000)
    assert dispatcher.state_in_userdata
    assert len(before) >= 2 and len(first[0]) > len(before)
    assert chosen.events == first[0] and chosen.report() == first[1] and np.array_equal(data.qpos, first[2])
    fresh = plant.make_data()
    dispatcher.start(fresh)  # a fresh run forgets the records read
    assert chosen.events == [] and chosen.report()["interventions_episodes"] == 0
    with control_callback(dispatcher):
        mujoco.mj_step(plant.model, fresh, 4000)
    assert chosen.events == first[0] and chosen.report() == first[1]
