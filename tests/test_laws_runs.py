"""Laws through the whole pipeline: information limits, errors, state, plugins, arms, suites."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import mujoco
import numpy as np
import pytest

from mjbench.laws import Command, Law, LawError, LogField
from mjbench.laws.build import make_laws
from mjbench.scenario import load_scenario
from mjbench.runner import run_scenario
from mjbench.scenario.parts import plant_parts

REPO = Path(__file__).resolve().parents[1]
PAPER = REPO / "scenarios" / "paper.yaml"
EXAMPLE = REPO / "examples" / "laws" / "pd_consensus.py"
SHORT = ["duration=3", "analysis.window_start_s=1", "leader.command.start_s=0.5"]


def paper(*overrides):
    return load_scenario(PAPER, SHORT + list(overrides))


def cli(*args, cwd, env=None):
    return subprocess.run([sys.executable, "-m", "mjbench.cli", *map(str, args)], cwd=cwd, capture_output=True,
                          text=True, timeout=600, env=env)


class Spy(Law):
    """Records everything it is handed; applies zero volts."""

    name = "spy"
    seen: list = []

    def setup(self, context):
        self.context = context
        Spy.seen.append(("context", context))

    def step(self, inputs):
        Spy.seen.append(("inputs", self.context.name, inputs))
        return Command(0.0, float(inputs.measurement[0]))


def _reachable_types(obj, depth=0, seen=None):
    seen = set() if seen is None else seen
    if id(obj) in seen or depth > 6:
        return set()
    seen.add(id(obj))
    types = {type(obj)}
    children = []
    if isinstance(obj, dict):
        children = list(obj.values())
    elif isinstance(obj, (list, tuple)):
        children = list(obj)
    elif hasattr(obj, "__dict__") and not isinstance(obj, type):
        children = list(vars(obj).values())
    for child in children:
        types |= _reachable_types(child, depth + 1, seen)
    return types


def test_a_law_is_handed_only_its_own_readings_its_in_neighbours_messages_and_the_leader_if_linked():
    Spy.seen = []
    scenario = paper("controller.implementation=reference")
    run_scenario(scenario, law=Spy)
    contexts = [e[1] for e in Spy.seen if e[0] == "context"]
    inputs = [(e[1], e[2]) for e in Spy.seen if e[0] == "inputs"]
    assert [c.name for c in contexts] == ["agent1", "agent2", "agent3"]
    forbidden = (mujoco.MjModel, mujoco.MjData)
    for c in contexts:
        assert not any(issubclass(t, forbidden) for t in _reachable_types(c))
    resolution = scenario.sensors.cart_encoder_m_per_count
    for name, i in inputs[:300]:
        assert not any(issubclass(t, forbidden) for t in _reachable_types(i))
        assert i.all_measurements is None
        assert not i.measurement.flags.writeable
        counts = i.measurement[0] / resolution
        assert abs(counts - round(counts)) < 1e-6  # the encoder reading, not MuJoCo's state
        if name == "agent1":
            assert i.neighbour_messages == () and isinstance(i.leader_message, float)
        else:
            assert len(i.neighbour_messages) == 1 and i.leader_message is None
    # agent2 hears agent1's broadcast of the previous period, agent3 agent2's
    by_tick = {}
    for name, i in inputs:
        by_tick.setdefault(i.time_s, {})[name] = i
    ticks = sorted(by_tick)
    for earlier, later in zip(ticks[1000:1010], ticks[1001:1011]):
        assert by_tick[later]["agent2"].neighbour_messages[0] == by_tick[earlier]["agent1"].measurement[0]
        assert by_tick[later]["agent3"].neighbour_messages[0] == by_tick[earlier]["agent2"].measurement[0]


def _local_builtins():
    from mjbench.laws.registry import _builtins

    return sorted(name for name, cls in _builtins().items() if cls.information != "global")


def test_the_spy_covers_every_local_builtin_law():
    assert {"thesis", "lqi", "dob", "super_twisting", "l1_adaptive", "learned"} <= set(_local_builtins())


@pytest.mark.parametrize("name", _local_builtins())
def test_a_builtin_law_under_the_spy_is_handed_and_keeps_only_its_own_readings_and_messages(name):
    """The built-in law wrapped by a spy subclass: what setup and step are handed holds no MuJoCo
    object and no other agent's reading; after the run, nothing the law keeps reaches MuJoCo (it
    cannot have grabbed the true plant), and its messages are what it returned."""
    from mjbench.laws.registry import _builtins

    base = _builtins()[name]
    seen = []

    class SpyOnBuiltin(base):
        def setup(self, context):
            seen.append(("context", context, self))
            super().setup(context)

        def step(self, inputs):
            command = super().step(inputs)
            seen.append(("inputs", self.context.name, inputs, command))
            return command

    scenario = paper("controller.implementation=reference", "duration=1.5", "adaptation.switch_time_s=0.2")
    run_scenario(scenario, law=SpyOnBuiltin)
    forbidden = (mujoco.MjModel, mujoco.MjData)
    contexts = [e[1] for e in seen if e[0] == "context"]
    laws = [e[2] for e in seen if e[0] == "context"]
    assert [c.name for c in contexts] == ["agent1", "agent2", "agent3"]
    for c in contexts:
        assert c.all_agents == () and c.all_models == ()
        assert not any(issubclass(t, forbidden) for t in _reachable_types(c))
    for law in laws:
        assert not any(issubclass(t, forbidden) for t in _reachable_types(law))
        # the adaptive part ran (on from 0.2 s) and stayed within what it was handed
        if getattr(law, "adaptive", False) and hasattr(law, "W_hat"):
            assert np.abs(law.W_hat).max() > 0.0
    steps = [e for e in seen if e[0] == "inputs"]
    resolution = scenario.sensors.cart_encoder_m_per_count
    for _, agent, inputs, _ in steps[:600]:
        assert inputs.all_measurements is None and not inputs.measurement.flags.writeable
        assert abs(inputs.measurement[0] / resolution - round(inputs.measurement[0] / resolution)) < 1e-6
        assert not any(issubclass(t, forbidden) for t in _reachable_types(inputs))
        if agent == "agent1":
            assert inputs.neighbour_messages == () and isinstance(inputs.leader_message, float)
        else:
            assert len(inputs.neighbour_messages) == 1 and inputs.leader_message is None
    # agent2 hears agent1's message of the previous period (the law's own broadcast, y_r1)
    by_tick = {}
    for _, agent, inputs, command in steps:
        by_tick.setdefault(inputs.time_s, {})[agent] = (inputs, command)
    ticks = sorted(by_tick)
    for earlier, later in zip(ticks[500:510], ticks[501:511]):
        assert by_tick[later]["agent2"][0].neighbour_messages[0] == by_tick[earlier]["agent1"][1].message


def test_the_global_law_is_the_only_one_that_sees_every_agent():
    laws = make_laws(paper(), "lqr_centralized")
    assert all(law.context.all_agents == ("agent1", "agent2", "agent3") for law in laws.values())
    result = run_scenario(paper("controller.implementation=reference"), law="lqr_centralized")
    assert result.law == "lqr_centralized"
    assert result.metrics["agents"]["agent1"]["max_weight_norm"] is None


class Raises(Law):
    name = "raises"

    def step(self, inputs):
        if inputs.time_s > 0.5 and self.context.name == "agent2":
            raise ZeroDivisionError("my bug")
        return Command(0.0, 0.0)


class WrongShape(Law):
    name = "wrong_shape"

    def step(self, inputs):
        return Command(np.zeros(3), 0.0)


class ReturnsNaN(Law):
    name = "returns_nan"

    def step(self, inputs):
        return Command(float("nan") if inputs.time_s > 1.0 else 0.0, 0.0)


def test_a_law_that_raises_names_the_law_agent_and_time_and_the_log_stays_readable(tmp_path):
    from mjbench.laws.python_api import run
    from mjbench.io.replay import read_log

    with pytest.raises(LawError, match=r"law 'raises', agent 'agent2', t = 0\.50[0-9] s: step\(\) raised ZeroDivisionError: my bug"):
        run(paper("controller.implementation=reference"), law=Raises, out=tmp_path / "run")
    log = read_log(tmp_path / "run" / "run.mcap")
    assert log.finalized and 0.4 < log.series.time_s[-1] <= 0.51
    assert log.end["state"] == "failed"


def test_a_wrong_return_is_a_law_error_and_nan_is_the_monitors_non_finite_event():
    with pytest.raises(LawError, match="law 'wrong_shape', agent 'agent1'.*Command"):
        run_scenario(paper("controller.implementation=reference"), law=WrongShape)
    result = run_scenario(paper("controller.implementation=reference"), law=ReturnsNaN)
    assert result.ended["state"] == "stopped"
    assert "law 'returns_nan' returned voltage nan for agent 'agent1'" in result.ended["reason"]
    assert 1.0 < result.ended["time_s"] <= 1.1
    assert any(e.kind == "nonfinite" and e.agent == "agent1" for e in result.events)


def test_the_cli_turns_a_bad_law_into_exit_2_with_one_line(tmp_path):
    bad = tmp_path / "bad_law.py"
    bad.write_text(textwrap.dedent('''
        from mjbench.laws import Command, Law

        class Bad(Law):
            name = "bad_law"

            def step(self, inputs):
                raise RuntimeError("oops")
    '''))
    out = tmp_path / "out"
    done = cli("run", PAPER, "--plugin", bad, "--set", "controller.law=bad_law", *sum((["--set", s] for s in SHORT), []),
               "--out", out, cwd=tmp_path)
    assert done.returncode == 2, done.stderr
    assert "Traceback" not in done.stderr
    assert "law 'bad_law', agent 'agent1'" in done.stderr and "RuntimeError: oops" in done.stderr
    unknown = cli("run", PAPER, "--set", "controller.law=no_such_law", "--out", tmp_path / "unknown", cwd=tmp_path)
    assert unknown.returncode == 2 and "no law named 'no_such_law'" in unknown.stderr and "--plugin" in unknown.stderr
    assert not (tmp_path / "unknown").exists()
    missing = cli("run", PAPER, "--plugin", tmp_path / "nope.py", cwd=tmp_path)
    assert missing.returncode == 2 and "nope.py: no such file" in missing.stderr


class Counter(Law):
    """State that must rewind: an integrator of its own output."""

    name = "counter"
    fields = (LogField("total", "m s", "integral of the measured position"),)

    def __init__(self, gain: float = -30.0):
        self.gain = gain

    def setup(self, context):
        self.context = context
        self.total = 0.0

    def step(self, inputs):
        y = float(inputs.measurement[0])
        self.total += self.context.period_s * (y - (inputs.leader_message or 0.0))
        return Command(self.gain * self.total if self.context.name == "agent2" else 0.0, y)

    def log(self):
        return {"total": self.total}


@pytest.mark.parametrize("law", ["consensus", "thesis"])
def test_a_rewind_of_plant_and_controller_gives_the_same_trajectory(law):
    from mjbench.scenario.parts import communication_graph
    from mjbench.platform.builder import build_plant
    from mjbench.sim.callbacks import control_callback
    from mjbench.sim.dispatcher import AdaptationSchedule, NetworkDispatcher

    scenario = paper("adaptation.mode=on")
    plant = build_plant(plant_parts(scenario))
    dispatcher = NetworkDispatcher(scenario, plant, communication_graph(scenario), make_laws(scenario, law),
                                   AdaptationSchedule("on"))
    data = plant.make_data()
    dispatcher.start(data)
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    with control_callback(dispatcher):
        mujoco.mj_step(plant.model, data, 700)
        saved_plant = np.empty(mujoco.mj_stateSize(plant.model, spec))
        mujoco.mj_getState(plant.model, data, saved_plant, spec)
        saved = dispatcher.get_state()
        first = []
        for _ in range(500):
            mujoco.mj_step(plant.model, data)
            first.append(data.qpos.copy())
        mujoco.mj_setState(plant.model, data, saved_plant, spec)
        dispatcher.set_state(saved)
        second = []
        for _ in range(500):
            mujoco.mj_step(plant.model, data)
            second.append(data.qpos.copy())
    assert np.array_equal(np.array(first), np.array(second))
    assert not np.array_equal(first[0], first[-1])


def test_an_instance_is_copied_per_agent_and_run_so_nothing_leaks():
    prototype = Counter(gain=-30.0)
    before = dict(vars(prototype))
    scenario = paper("controller.implementation=reference")
    a = run_scenario(scenario, law=prototype)
    b = run_scenario(scenario, law=prototype)
    assert vars(prototype) == before
    assert np.array_equal(a.series.output_m, b.series.output_m)
    total = a.series.fields["agent1/total"]  # agent1 hears the leader: it integrates -y0
    assert a.series.field_units["agent2/total"] == "m s"
    assert total.shape == a.series.time_s.shape and np.isfinite(total).all() and total[-1] != 0.0
    from mjbench.io.report import metrics_with_fields

    assert a.metrics["law"] == {"name": "counter"}
    summary = metrics_with_fields(a.metrics, a.series)["law"]
    window = (a.series.time_s >= 1.0 - 1e-9) & (a.series.time_s <= 3.0 + 1e-9)
    assert summary["name"] == "counter"
    assert summary["fields"]["agent1"]["total"] == {"unit": "m s", "final": float(total[window][-1]),
                                                    "max_abs": float(np.max(np.abs(total[window])))}


def test_the_example_plugin_runs_through_run_with_its_fields_in_the_log_and_timeseries(tmp_path):
    from mjbench.io.replay import read_log
    from mjbench.sim.metrics import TimeSeries

    out = tmp_path / "run"
    done = cli("run", PAPER, "--plugin", EXAMPLE, "--set", "controller.law=pd_consensus",
               *sum((["--set", s] for s in SHORT), []), "--out", out, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    run_info = json.loads((out / "run.json").read_text())
    assert run_info["law"] == "pd_consensus" and run_info["controller_implementation"] == "reference"
    series = TimeSeries.load(out / "timeseries.npz")
    assert series.law == "pd_consensus" and set(series.fields) == {f"agent{i}/{f}" for i in (1, 2, 3) for f in ("r_m", "z")}
    log = read_log(out / "run.mcap")
    assert log.metadata["law"] == "pd_consensus"
    assert np.array_equal(log.series.fields["agent2/r_m"], series.fields["agent2/r_m"])
    # agent2's target is agent1's broadcast position of one period earlier
    assert np.allclose(series.fields["agent2/r_m"][5:], series.reference_output_m[5:, 1])
    assert (out / "figures" / "law_fields.png").is_file()


def test_compare_with_arms_runs_every_law_and_keeps_the_metrics_object(tmp_path):
    out = tmp_path / "cmp"
    done = cli("compare", PAPER, "--plugin", EXAMPLE, "--arms", "adaptive_off,consensus,pd_consensus:integral_gain=-5",
               *sum((["--set", s] for s in SHORT), []), "--out", out, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    comparison = json.loads((out / "comparison.json").read_text())
    assert list(comparison["arms"]) == ["adaptive_off", "consensus", "pd_consensus_integral_gain-5"]
    for metrics in comparison["arms"].values():
        assert set(metrics["agents"]) == {"agent1", "agent2", "agent3"}
        assert "rms_tracking_error_m" in metrics["agents"]["agent1"]
    assert json.loads((out / "pd_consensus_integral_gain-5" / "run.json").read_text())["law_settings"] == {"integral_gain": -5}
    assert "consensus/adaptive_off" in done.stdout
    bad = cli("compare", PAPER, "--arms", "adaptive_off,sigma_mod:nope=1", "--out", tmp_path / "bad", cwd=tmp_path)
    assert bad.returncode == 2 and "has no setting 'nope'" in bad.stderr and not (tmp_path / "bad").exists()


def test_laws_lists_builtins_plugins_and_entry_points(tmp_path):
    site = tmp_path / "site"
    (site / "mylaws_pkg").mkdir(parents=True)
    (site / "mylaws_pkg" / "__init__.py").write_text(textwrap.dedent('''
        from mjbench.laws import Command, Law

        class Zero(Law):
            name = "zero_from_package"
            summary = "zero volts, from an installed package"

            def step(self, inputs):
                return Command(0.0, 0.0)
    '''))
    dist = site / "mylaws_pkg-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: mylaws-pkg\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("[mjbench.laws]\nzero_from_package = mylaws_pkg:Zero\n")
    import os

    env = dict(os.environ, PYTHONPATH=str(site))
    done = cli("laws", "--plugin", EXAMPLE, cwd=tmp_path, env=env)
    assert done.returncode == 0, done.stderr
    names = [line.split()[0] for line in done.stdout.splitlines()]
    for name in ("thesis", "sigma_mod", "e_mod", "friction_comp", "consensus", "lqr_centralized", "pd_consensus",
                 "zero_from_package", "adaptive_off", "adaptive_on"):
        assert name in names, done.stdout
    assert "CENTRALIZED" in done.stdout


def test_a_scenario_file_alone_never_imports_code(tmp_path):
    marker = tmp_path / "imported"
    plugin = tmp_path / "evil.py"
    plugin.write_text(f"open({str(marker)!r}, 'w').write('x')\n")
    scenario = tmp_path / "s.yaml"
    scenario.write_text(f"base: {PAPER}\ncontroller: {{law: evil}}\n")
    done = cli("run", scenario, cwd=tmp_path)
    assert done.returncode == 2 and not marker.exists()


def test_a_small_suite_writes_a_leaderboard_and_resumes(tmp_path):
    suite = tmp_path / "suites" / "small.yaml"
    suite.parent.mkdir()
    suite.write_text(textwrap.dedent(f'''
        name: small
        duration: 3.0
        seeds: [0, 1]
        initial_angle_jitter_rad: 0.002
        baseline: adaptive_off
        scenarios:
          - {{name: paper, scenario: {PAPER}, set: {{analysis.window_start_s: 1, leader.command.start_s: 0.5}}}}
          - name: cut
            scenario: {REPO / "scenarios" / "adverse" / "link_cut.yaml"}
            set: {{analysis.window_start_s: 1, leader.command.start_s: 0.5, faults.0.start_s: 1.0, faults.0.end_s: 2.0}}
        laws: [adaptive_off, adaptive_on, consensus]
    '''))
    out = tmp_path / "board"
    done = cli("suite", suite, "--out", out, "--jobs", "2", cwd=tmp_path)
    assert done.returncode == 0, done.stderr + done.stdout
    board = json.loads((out / "leaderboard.json").read_text())
    assert set(board["laws"]) == {"adaptive_off", "adaptive_on", "consensus"}
    base = board["laws"]["adaptive_off"]["summary"]
    assert base["rms_tracking_error_ratio"]["mean"] == 1.0 and base["rms_tracking_error_ratio"]["n"] == 4
    consensus = board["laws"]["consensus"]
    assert consensus["scenarios"]["paper"]["agents"]["agent1"]["max_weight_norm"] is None
    assert set(consensus["scenarios"]["paper"]["seeds"]) == {"0", "1"}
    seeds = consensus["scenarios"]["paper"]["seeds"]
    assert seeds["0"]["agent1"]["rms_pendulum_angle_rad"] != seeds["1"]["agent1"]["rms_pendulum_angle_rad"]
    for name in ("leaderboard.csv", "leaderboard.md", "leaderboard.png", "runs.jsonl"):
        assert (out / name).is_file()
    assert "| consensus |" in (out / "leaderboard.md").read_text()
    again = cli("suite", suite, "--out", out, cwd=tmp_path)
    assert again.returncode == 0 and "ran 0 runs" in again.stdout and "12 already recorded" in again.stdout
    # tools/suite_breakdown.py (the README's per-scenario paragraph): its cells pool to the board's score
    sys.path.insert(0, str(REPO / "tools"))
    try:
        from suite_breakdown import breakdown, markdown
    finally:
        sys.path.remove(str(REPO / "tools"))
    entries, table = breakdown(str(suite), str(out))
    assert entries == ["paper", "cut"] and set(table) == set(board["laws"])
    for arm, cells in table.items():
        scores = [score for entry in entries for score in cells[entry][0]]
        assert len(scores) == 4
        assert abs(sum(scores) / 4 - board["laws"][arm]["summary"]["score"]["mean"]) < 1e-12
    assert table["adaptive_off"]["paper"][0] == [1.0, 1.0]
    assert markdown(entries, table).count("\n") == 2 + len(table)


def test_a_sweep_can_vary_the_law_and_its_arms_keep_that_law(tmp_path):
    from mjbench.sweep.plan import load_plan

    folder = tmp_path / "scenarios" / "sweeps"
    folder.mkdir(parents=True)
    (tmp_path / "scenarios" / "paper.yaml").write_text(PAPER.read_text())
    sweep = folder / "laws.yaml"
    sweep.write_text(textwrap.dedent('''
        name: laws
        base: ../paper.yaml
        duration: 12.0
        axes:
          - {name: law, key: controller.law, values: [thesis, sigma_mod, consensus]}
        arms: [adaptive_off, adaptive_on]
    '''))
    plan = load_plan(sweep)
    got = [(spec.scenario.controller.law, spec.arm, spec.scenario.adaptation.mode) for spec in plan.runs]
    assert got == [(law, arm, mode) for law in ("thesis", "sigma_mod", "consensus")
                   for arm, mode in (("adaptive_off", "off"), ("adaptive_on", "switch"))]


def test_the_shipped_suite_expands_to_every_law_scenario_and_seed():
    from mjbench.suite.plan import load_suite_plan

    plan = load_suite_plan(REPO / "scenarios" / "suites" / "thesis.yaml", split="test")
    assert [a.label for a in plan.arms] == ["adaptive_off", "adaptive_on", "sigma_mod", "e_mod", "friction_comp",
                                           "consensus", "lqi", "dob", "super_twisting", "l1_adaptive", "learned",
                                           "lqr_centralized"]
    assert len(plan.scenario_names) == 11 and plan.seeds == [10, 11, 12, 13, 14]
    assert len(plan.runs) == 11 * 12 * 5 and all(plan.seeded.values())
    faults = {r.scenario_name: {f.kind for f in r.scenario.faults} for r in plan.runs}
    assert sum(1 for kinds in faults.values() if kinds) >= 5 and {"sensor_noise"} in faults.values()
    assert {kind for kinds in faults.values() for kind in kinds} == {"sensor_noise", "actuator_deadzone", "link_cut",
                                                                     "link_delay"}
    assert {r.scenario.duration for r in plan.runs} == {150.0}
    angles = {(r.seed, r.scenario.platform.carts[0].initial_angle_rad) for r in plan.runs}
    assert len({a for _, a in angles}) == 5 and all(abs(a) <= 0.002 for _, a in angles)
    friction = {r.scenario_name: r.scenario.uncertainty.friction.coulomb_n for r in plan.runs}
    assert sorted({friction["paper"], friction["friction_low"], friction["friction_high"]}) == [0.5, 1.0, 2.0]
    assert all(0.6 <= friction[f"plants.v{k}"] <= 1.6 for k in range(4))
