"""The compiled controller (mjbench.fast) against the readable reference dispatcher.

The fast path must reproduce the reference trajectory to 1e-12 over a few thousand steps
with everything on: quantized encoders and derivative filters, LuGre friction and the
cable, the leader moving, the adaptation switched on mid-run (W_hat sub-steps and
projection). On this machine kind it is in fact bit for bit (docs/performance.md).
"""

import signal

import mujoco
import numpy as np
import pytest

from mjbench.control.network_setup import make_agents
from mjbench.scenario.parts import communication_graph, gain_settings, plant_parts
from mjbench.platform.builder import build_plant
from mjbench.scenario import load_scenario, load_scenario_text
from mjbench.sim.callbacks import control_callback
from mjbench.sim.dispatcher import AdaptationSchedule, NetworkDispatcher
from fast_path import fast_path_or_skip

fast = fast_path_or_skip("the fast controller needs a C compiler")
FastNetworkDispatcher = fast.FastNetworkDispatcher

TOL = 1e-12
MOVING = [
    "leader.command.start_s=0.2",
    "leader.command.half_period_s=0.8",
    "adaptation.mode=switch",
    "adaptation.switch_time_s=0.6",
]


def _scenario(extra=(), path="scenarios/paper.yaml"):
    return load_scenario(path, MOVING + list(extra))


def _make(cls, scenario, plant=None, **kwargs):
    plant = plant or build_plant(plant_parts(scenario))
    schedule = AdaptationSchedule(scenario.adaptation.mode, scenario.adaptation.switch_time_s)
    dispatcher = cls(scenario, plant, communication_graph(scenario), make_agents(plant_parts(scenario), gain_settings(scenario)), schedule, **kwargs)
    data = plant.make_data()
    dispatcher.start(data)
    return plant, dispatcher, data


FIELDS = ("qpos", "qvel", "act", "ctrl", "weight_norms", "messages", "leader", "measurements")


def _trajectory(cls, scenario, steps, plant=None, install=None):
    plant, dispatcher, data = _make(cls, scenario, plant)
    rows = {name: [] for name in FIELDS}
    with control_callback(install(dispatcher) if install else dispatcher):
        for _ in range(steps):
            mujoco.mj_step(plant.model, data)
            latest = dispatcher.latest
            rows["qpos"].append(data.qpos.copy())
            rows["qvel"].append(data.qvel.copy())
            rows["act"].append(data.act.copy())
            rows["ctrl"].append(data.ctrl.copy())
            rows["weight_norms"].append(dispatcher.weight_norms())
            rows["messages"].append(latest.reference_outputs)
            rows["leader"].append([latest.time_s, latest.leader_output_m, latest.command_m, latest.adaptation_on])
            rows["measurements"].append(np.concatenate(latest.measurements))
    states = [np.concatenate([a.xr, [a.zr, a.z], a.W_hat[:, 0]]) for a in dispatcher.agents]
    return {name: np.array(v) for name, v in rows.items()}, states, dispatcher


def _assert_same(a, b):
    if isinstance(a, dict):
        for name in a:
            _assert_same(a[name], b[name])
        return
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    assert a.shape == b.shape
    assert np.all(np.isfinite(a))
    assert np.max(np.abs(a - b)) <= TOL


def test_fast_matches_reference_with_sensors_friction_cable_and_adaptation_switching():
    scenario = _scenario()
    assert not scenario.sensors.ideal and scenario.uncertainty.enabled
    ref, ref_states, ref_d = _trajectory(NetworkDispatcher, scenario, 3000)
    got, got_states, got_d = _trajectory(FastNetworkDispatcher, scenario, 3000)
    _assert_same(ref, got)
    _assert_same(np.concatenate(ref_states), np.concatenate(got_states))
    # the run exercised what it should: the switch at 0.6 s, weights moving, the carts moving
    assert ref_d.last_tick == got_d.last_tick == 2999
    norms = got["weight_norms"]
    assert norms[:600].max() == 0.0 and norms[-1].min() > 0.0
    assert got["leader"][:600, 3].sum() == 0 and got["leader"][600:, 3].all()
    assert np.ptp(got["qpos"][:, 0]) > 0.01


def test_fast_matches_reference_at_the_projection_bound_with_substeps():
    """A small W_max drives every column into the projection's boundary layer and onto the guard."""
    scenario = _scenario(["adaptation.mode=on", "controller.w_max=0.3"])
    ref, _, _ = _trajectory(NetworkDispatcher, scenario, 2500)
    got, _, d = _trajectory(FastNetworkDispatcher, scenario, 2500)
    _assert_same(ref, got)
    norms = got["weight_norms"]
    assert 0.29 < norms[:, 0].max() <= 0.3 + 1e-12  # in the projection's boundary layer, held by the bound


def test_fast_matches_reference_ring_rk4_multirate_ideal_sensors_sine():
    scenario = _scenario(
        ["graph.preset=ring", "physics.integrator=RK4", "physics.timestep_s=0.0005", "control.period_s=0.002",
         "leader.command.kind=sine", "sensors.ideal=true"]
    )
    ref, _, ref_d = _trajectory(NetworkDispatcher, scenario, 1500)
    got, _, d = _trajectory(FastNetworkDispatcher, scenario, 1500)
    _assert_same(ref, got)
    # 1500 steps of 0.5 ms, ticks of 2 ms; RK4's last stage of the last step reaches t = 0.75 s
    assert d.last_tick == ref_d.last_tick == 375


def test_ramp_and_step_commands_and_weighted_graph():
    text_graph = [
        "graph.preset=none",
        "graph.edges=[[agent1, agent2], [agent2, agent3], [agent3, agent2], [agent1, agent3]]",
        "graph.weights=[0.5, 2.0, 1.5, 0.7]",
        "graph.leader_edges=[agent1, agent3]",
    ]
    for kind in ("ramp", "step"):
        scenario = _scenario([f"leader.command.kind={kind}", "adaptation.mode=on"] + text_graph)
        ref, _, _ = _trajectory(NetworkDispatcher, scenario, 800)
        got, _, _ = _trajectory(FastNetworkDispatcher, scenario, 800)
        _assert_same(ref, got)


def test_runner_fast_implementation_gives_the_reference_result():
    from mjbench.runner import run_scenario

    overrides = MOVING + ["duration=1.5", "analysis.window_start_s=0.2"]
    ref = run_scenario(load_scenario("scenarios/paper.yaml", overrides), progress=False)
    got = run_scenario(load_scenario("scenarios/paper.yaml", overrides + ["controller.implementation=fast"]),
                       progress=False)
    for name in ("time_s", "output_m", "reference_output_m", "leader_output_m", "command_m", "voltage_v",
                 "weight_norm"):
        _assert_same(getattr(ref.series, name), getattr(got.series, name))
    assert np.array_equal(np.isnan(ref.series.angle_rad), np.isnan(got.series.angle_rad))
    assert np.array_equal(ref.series.adaptation_on, got.series.adaptation_on)
    assert ref.series.time_s.size == 150


def test_extra_mj_forward_calls_do_not_advance_the_controller():
    scenario = _scenario()
    clean, _, _ = _trajectory(FastNetworkDispatcher, scenario, 300)
    plant, dispatcher, data = _make(FastNetworkDispatcher, scenario)
    rows = []
    with control_callback(dispatcher):
        for _ in range(300):
            mujoco.mj_step(plant.model, data)
            mujoco.mj_forward(plant.model, data)  # a renderer or a sensor recomputation
            rows.append(data.qpos.copy())
    assert np.array_equal(np.array(rows), clean["qpos"])
    assert dispatcher.last_tick == 300  # the last forward, at t = 0.3 s, pre-empts tick 300


def test_python_callable_path_equals_the_c_callback():
    scenario = _scenario()
    c_path, _, _ = _trajectory(FastNetworkDispatcher, scenario, 800)
    py_path, _, _ = _trajectory(FastNetworkDispatcher, scenario, 800, install=lambda d: (lambda m, x: d(m, x)))
    for name in FIELDS:
        assert np.array_equal(c_path[name], py_path[name])


def test_on_tick_runs_every_record_interval_by_default_or_every_tick():
    scenario = _scenario()
    plant, dispatcher, data = _make(FastNetworkDispatcher, scenario)
    assert dispatcher.on_tick_every == 10  # record_period 10 ms / control period 1 ms
    ticks = []
    dispatcher.on_tick = lambda d: ticks.append((d.last_tick, d.latest.time_s))
    with control_callback(dispatcher):
        mujoco.mj_step(plant.model, data, nstep=55)
    assert [t for t, _ in ticks] == [0, 10, 20, 30, 40, 50]
    assert ticks[1][1] == pytest.approx(0.010)
    dispatcher.on_tick_every = 1
    with control_callback(dispatcher):
        mujoco.mj_step(plant.model, data, nstep=3)
    assert [t for t, _ in ticks[6:]] == [55, 56, 57]


def test_an_exception_in_on_tick_stops_mj_step_and_is_kept():
    scenario = _scenario()
    plant, dispatcher, data = _make(FastNetworkDispatcher, scenario, on_tick_every=1)

    def hook(d):
        if d.last_tick == 5:
            raise ValueError("sink full")

    dispatcher.on_tick = hook
    with control_callback(dispatcher):
        with pytest.raises(mujoco.FatalError, match="on_tick hook raised ValueError: sink full"):
            for _ in range(20):
                mujoco.mj_step(plant.model, data)
    assert isinstance(dispatcher.hook_error, ValueError)


def test_ctrl_c_inside_on_tick_is_raised_once_mj_step_returns():
    scenario = _scenario()
    plant, dispatcher, data = _make(FastNetworkDispatcher, scenario, on_tick_every=1)

    def hook(d):
        if d.last_tick == 7:
            raise KeyboardInterrupt

    dispatcher.on_tick = hook
    steps = 0
    # the kernel raises it with PyErr_SetInterrupt, which goes through Python's SIGINT handler;
    # Python installs none when it starts with SIGINT ignored (a shell's background job)
    previous = signal.getsignal(signal.SIGINT)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with control_callback(dispatcher):
            with pytest.raises(KeyboardInterrupt):
                for _ in range(50):
                    mujoco.mj_step(plant.model, data)
                    steps += 1
    finally:
        if previous is not None:
            signal.signal(signal.SIGINT, previous)
    # the mj_step of tick 7 completes (t = 8 ms), then Python raises as the call returns
    assert steps == 7 and data.time == pytest.approx(0.008)


def test_state_in_userdata_is_saved_and_restored_with_the_plant():
    scenario = _scenario(["adaptation.mode=on"])
    plant, dispatcher, data = _make(FastNetworkDispatcher, scenario)
    roomy = fast.plant_with_userdata(plant, dispatcher.state_size)
    plant2, d2, data2 = _make(FastNetworkDispatcher, scenario, plant=roomy)
    assert d2.state_in_userdata and not dispatcher.state_in_userdata
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    saved = np.zeros(mujoco.mj_stateSize(roomy.model, spec))
    with control_callback(d2):
        mujoco.mj_step(roomy.model, data2, nstep=400)
        mujoco.mj_getState(roomy.model, data2, saved, spec)
        mujoco.mj_step(roomy.model, data2, nstep=400)
        first = (data2.qpos.copy(), d2.weight_norms(), d2.last_tick)
        mujoco.mj_setState(roomy.model, data2, saved, spec)
        assert d2.last_tick == 399
        mujoco.mj_step(roomy.model, data2, nstep=400)
        again = (data2.qpos.copy(), d2.weight_norms(), d2.last_tick)
    assert np.array_equal(first[0], again[0]) and np.array_equal(first[1], again[1]) and first[2] == again[2] == 799
    # the external-state path on the builder's plant gives the same trajectory
    with control_callback(dispatcher):
        mujoco.mj_step(plant.model, data, nstep=800)
    assert np.array_equal(data.qpos, first[0])


def test_c_log_equals_the_python_recorder():
    from mjbench.sim.recorder import Recorder

    scenario = _scenario()
    plant, dispatcher, data = _make(FastNetworkDispatcher, scenario)
    recorder = Recorder(plant, dispatcher.names, 1000, 10, data)
    dispatcher.on_tick = recorder
    dispatcher.attach_log(1000 // 10 + 1, 10)
    with control_callback(dispatcher):
        mujoco.mj_step(plant.model, data, nstep=1000)
    ref, got = recorder.series(), dispatcher.log_series()
    assert set(ref.fields) == {f"{n}/{f}" for n in ref.agents for f in ("W_hat", "W_hat_norm", "W_max", "z", "x_r", "z_r")}
    for name in ref.agents:  # the declared field equals the kernel's weight-norm column
        assert np.array_equal(ref.fields[f"{name}/W_hat_norm"], got.weight_norm[:, ref.agents.index(name)])
    for name in ref.__dataclass_fields__:
        a, b = getattr(ref, name), getattr(got, name)
        if name in ("fields", "field_units"):
            continue  # the C log keeps the standard columns only (the fields are checked above)
        if name in ("agents", "law"):
            assert a == b
        else:
            assert np.array_equal(a, b, equal_nan=True), name


def test_dispatchers_coexist_each_with_its_own_state():
    scenario = _scenario()
    alone, _, _ = _trajectory(FastNetworkDispatcher, scenario, 400)
    plant_a, a, data_a = _make(FastNetworkDispatcher, scenario)
    plant_b, b, data_b = _make(FastNetworkDispatcher, _scenario(["controller.w_max=0.5"]))
    for _ in range(4):  # interleave the two runs, 100 steps at a time
        with control_callback(a):
            mujoco.mj_step(plant_a.model, data_a, nstep=100)
        with control_callback(b):
            mujoco.mj_step(plant_b.model, data_b, nstep=100)
    assert np.array_equal(data_a.qpos, alone["qpos"][-1])
    assert a.last_tick == b.last_tick == 399


def test_agent_views_read_and_write_the_state_and_expose_the_constants():
    scenario = _scenario()
    plant, dispatcher, data = _make(FastNetworkDispatcher, scenario)
    view = dispatcher.agents[0]
    assert view.W_max == 2.0 and view.W_hat.shape == (5, 1) and view.xr.shape == (4,)
    view.z = 0.25
    assert dispatcher.state[dispatcher.params.layout.agents[0].z] == 0.25
    assert dispatcher.latest.voltages_v is None  # no tick yet


def test_no_compiler_gives_a_clear_error(monkeypatch):
    from mjbench.fast import build

    monkeypatch.setenv("CC", "no-such-compiler-mjbench")
    with pytest.raises(build.FastPathUnavailable, match="no C compiler found"):
        build.find_compiler()
    assert issubclass(build.FastPathUnavailable, ImportError)  # the runner's make_dispatcher catches it


def test_the_kernel_is_cached_between_processes(tmp_path, monkeypatch):
    from mjbench.fast import build

    monkeypatch.setenv("MJBENCH_CACHE_DIR", str(tmp_path))
    path = build.build_kernel()
    assert path.parent == tmp_path and path.is_file()
    mtime = path.stat().st_mtime_ns
    assert build.build_kernel() == path and path.stat().st_mtime_ns == mtime
