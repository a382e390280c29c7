"""The Python dispatcher's overhead measurement (mjbench/bench.py: bench_python_laws) and what it
relies on: the dispatcher itself does not perturb the physics. No timing is asserted."""

import math

import mujoco
import numpy as np
import pytest

from mjbench.bench import (BENCH_OVERRIDES, ExamplePDLaw, ExamplePDLawNumpy, ReplayLaw, TrivialLaw,
                           bench_python_laws, recorded_voltages)
from mjbench.scenario.parts import communication_graph, plant_parts
from mjbench.laws.build import make_laws
from mjbench.platform.builder import build_plant
from mjbench.scenario import load_scenario
from mjbench.sim.callbacks import control_callback
from mjbench.sim.dispatcher import AdaptationSchedule, NetworkDispatcher

STEPS = 400


@pytest.fixture(scope="module")
def paper():
    scenario = load_scenario("scenarios/paper.yaml", list(BENCH_OVERRIDES))
    plant = build_plant(plant_parts(scenario))
    graph = communication_graph(scenario)
    schedule = AdaptationSchedule(scenario.adaptation.mode, scenario.adaptation.switch_time_s)
    return scenario, plant, graph, schedule


def _closed_loop_qpos(paper, law, steps=STEPS):
    """qpos after every step of a run with the Python dispatcher running ``law``."""
    scenario, plant, graph, schedule = paper
    dispatcher = NetworkDispatcher(scenario, plant, graph, make_laws(scenario, law), schedule)
    data = plant.make_data()
    dispatcher.start(data)
    out = np.empty((steps, plant.model.nq))
    with control_callback(dispatcher):
        for k in range(steps):
            mujoco.mj_step(plant.model, data)
            out[k] = data.qpos
    return out, data, dispatcher


def _bits(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64).view(np.uint64)


def test_the_overhead_measurement_returns_finite_positive_numbers(paper):
    scenario = paper[0]
    report = bench_python_laws(scenario, steps=200, repeat=2)
    assert report["agents"] == 3 and report["steps"] == 200 and report["repeat"] == 2
    for key in ("python_dispatcher_overhead", "example_python_law", "example_python_law_numpy"):
        entry = report[key]
        assert set(entry) >= {"us_per_step", "cpu_us_per_step", "repeats_us", "repeats_cpu_us", "measured_as"}, key
        assert len(entry["repeats_us"]) == 2 and len(entry["repeats_cpu_us"]) == 2
        assert math.isfinite(entry["us_per_step"]) and math.isfinite(entry["cpu_us_per_step"]), key
    # the dispatcher's work and the numpy law's are far above the timing noise of a short run;
    # the float law's own cost is small, so only its finiteness is checked
    for key in ("python_dispatcher_overhead", "example_python_law_numpy"):
        assert report[key]["us_per_step"] > 0 and report[key]["cpu_us_per_step"] > 0, key
    for name in ("raw_mj_step", "trivial_law", "example_law", "example_law_replay", "example_law_numpy",
                 "example_law_numpy_replay"):
        run = report["runs"][name]
        assert run["us_per_step"] > 0 and run["cpu_us_per_step"] > 0 and math.isfinite(run["us_per_step"]), name


def test_the_trivial_law_run_is_bit_identical_to_raw_stepping(paper):
    """The dispatcher with a law returning Command(0.0, 0.0) gives the same trajectory as plain
    mj_step with zero voltages: what the overhead row subtracts is the same physics."""
    _, plant, _, _ = paper
    closed, data, dispatcher = _closed_loop_qpos(paper, TrivialLaw)
    raw = plant.make_data()
    expected = np.empty_like(closed)
    for k in range(STEPS):
        mujoco.mj_step(plant.model, raw)
        expected[k] = raw.qpos
    assert not np.allclose(expected[0], expected[-1])  # the plant moved (the pendulums fall)
    assert np.array_equal(_bits(closed), _bits(expected))
    assert np.array_equal(_bits(data.qvel), _bits(raw.qvel)) and not data.ctrl.any()
    assert dispatcher.last_tick == STEPS - 1
    latest = dispatcher.latest
    assert np.array_equal(latest.voltages_v, np.zeros(3)) and np.array_equal(latest.messages, np.zeros(3))
    assert all(not x.flags.writeable for x in latest.measurements)


def test_a_replay_of_a_laws_voltages_has_its_physics(paper):
    """What the example-law row subtracts: ReplayLaw of the law's own voltages retraces its run."""
    scenario, plant, graph, schedule = paper
    for law in (ExamplePDLaw, ExamplePDLawNumpy):
        voltages = recorded_voltages(scenario, plant, graph, schedule, law, STEPS)
        assert len(voltages) == 3 and all(len(v) == STEPS for v in voltages)
        assert all(type(u) is float for v in voltages for u in v)
        original, _, _ = _closed_loop_qpos(paper, law)
        replayed, _, _ = _closed_loop_qpos(paper, ReplayLaw(voltages))
        assert np.array_equal(_bits(original), _bits(replayed)), law.__name__


def test_the_two_example_laws_are_the_same_control_law(paper):
    """The float and the numpy version of the example differ in cost, not in what they compute."""
    fast, _, d_fast = _closed_loop_qpos(paper, ExamplePDLaw)
    slow, _, d_slow = _closed_loop_qpos(paper, ExamplePDLawNumpy)
    np.testing.assert_allclose(fast, slow, rtol=0, atol=1e-9)
    assert np.abs(d_fast.latest.commanded_voltages_v).max() > 0
