"""Vectorized laws: alone (R = 1 through the reference dispatcher) and in lockstep (R runs, the
kernel's L_EXTERNAL phases around one call of the law per agent per tick), against each run
alone, bit for bit; what the law is handed; the refusals."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mjbench.laws import Command, Law, LawError, LogField
from mjbench.laws.registry import get_law, load_plugin
from mjbench.runner import run_scenario
from mjbench.scenario import load_scenario

REPO = Path(__file__).resolve().parents[1]
PAPER = REPO / "scenarios" / "paper.yaml"
EXAMPLE = REPO / "examples" / "laws" / "pd_consensus.py"
SHORT = ["duration=3", "analysis.window_start_s=1", "leader.command.start_s=0.5", "leader.command.half_period_s=1"]
SIGNALS = ("time_s", "output_m", "reference_output_m", "leader_output_m", "command_m", "angle_rad", "voltage_v",
           "weight_norm", "adaptation_on")


def paper(*overrides):
    return load_scenario(PAPER, SHORT + list(overrides))


def example_law():
    load_plugin(EXAMPLE)
    return get_law("pd_consensus")


class PlainPD(Law):
    """examples/laws/pd_consensus.py as it was before the fast form: the per-agent API, Python floats."""

    name = "pd_plain"
    fields = (LogField("r_m", "m"), LogField("z", "m s"))

    def __init__(self, integral_gain: float = 0.0):
        self.integral_gain = float(integral_gain)

    def setup(self, context):
        self.context = context
        self.k = [float(v) for v in context.K1[0]]
        self.c = [float(v) for v in context.C[0]]
        self.weights = list(context.in_weights)
        self.total = sum(self.weights) + context.leader_gain
        self.dt = context.period_s
        self.r = 0.0
        self.z = 0.0

    def step(self, inputs):
        acc = sum(a * m for a, m in zip(self.weights, inputs.neighbour_messages))
        if inputs.leader_message is not None:
            acc += inputs.leader_message
        r = acc / self.total
        x = inputs.measurement
        y = sum(c * v for c, v in zip(self.c, x))
        u = -sum(k * (v - c * r) for k, c, v in zip(self.k, self.c, x)) - self.integral_gain * self.z
        self.z += self.dt * (y - r)
        self.r = r
        return Command(u, y, r)

    def log(self):
        return {"r_m": self.r, "z": self.z}


def assert_same_series(a, b, *, fields: dict | None = None):
    for name in SIGNALS:
        assert np.array_equal(getattr(a, name), getattr(b, name), equal_nan=True), name
    renamed = fields or {}
    assert {renamed.get(k, k) for k in a.fields} == set(b.fields)
    for key, values in a.fields.items():
        assert np.array_equal(values, b.fields[renamed.get(key, key)], equal_nan=True), key


# --- alone: R = 1 through the reference dispatcher -------------------------------------------


def test_the_vectorized_example_alone_is_the_plain_per_agent_law_bit_for_bit():
    """The shipped example in the fast form, run alone (R = 1 through the reference dispatcher),
    gives the trajectory, metrics and logged fields of the same law written per agent in Python
    floats (numpy's sum of n < 8 numbers is Python's left-to-right sum)."""
    scenario = paper("duration=6")
    plain = run_scenario(scenario, law=PlainPD(-5.0))
    fast = run_scenario(scenario, law=example_law()(-5.0))
    assert fast.law == "pd_consensus" and fast.implementation == "reference"
    assert fast.series.law == "pd_consensus"
    assert_same_series(plain.series, fast.series)
    assert plain.metrics["agents"] == fast.metrics["agents"]
    assert np.abs(fast.series.output_m).max() > 0.01  # it moved


class VectorSpy(Law):
    """A vectorized law that records what it is handed; applies zero volts."""

    name = "vector_spy"
    vectorized = True
    seen: list = []

    def setup(self, context):
        self.context = context

    def step(self, inputs):
        VectorSpy.seen.append((self.context, inputs))
        return Command(np.zeros(inputs.measurement.shape[0]), inputs.measurement[:, 0].copy())


def test_a_vectorized_law_alone_is_handed_one_row_of_its_own_readings_and_its_in_neighbours_messages():
    VectorSpy.seen = []
    scenario = paper("duration=0.2", "analysis.window_start_s=0")
    run_scenario(scenario, law=VectorSpy)
    by_tick: dict = {}
    for context, inputs in VectorSpy.seen:
        name = context.name
        assert inputs.measurement.shape == (1, context.n_states) and not inputs.measurement.flags.writeable
        assert inputs.neighbour_messages.shape == ((1, 0) if name == "agent1" else (1, 1))
        assert (inputs.leader_message is not None) == (name == "agent1")
        if inputs.leader_message is not None:
            assert inputs.leader_message.shape == (1,)
        by_tick.setdefault(inputs.time_s, {})[name] = inputs
    ticks = sorted(by_tick)
    assert len(ticks) == 200
    for earlier, later in zip(ticks[:-1], ticks[1:]):  # agent2 hears agent1's reading of the period before
        assert by_tick[later]["agent2"].neighbour_messages[0, 0] == by_tick[earlier]["agent1"].measurement[0, 0]
        assert by_tick[later]["agent3"].neighbour_messages[0, 0] == by_tick[earlier]["agent2"].measurement[0, 0]


class WrongShape(Law):
    name = "wrong_shape"
    vectorized = True

    def step(self, inputs):
        return Command(np.zeros(3), 0.0)


def test_a_vectorized_law_returning_the_wrong_shape_is_a_law_error_naming_it():
    with pytest.raises(LawError, match=r"wrong_shape.*agent1.*voltage_v.*shape"):
        run_scenario(paper("duration=0.1", "analysis.window_start_s=0"), law=WrongShape)


# --- lockstep: R runs, one call of the law per agent per tick --------------------------------

LAW = ["controller.law=pd_consensus", "controller.law_settings.integral_gain=-5"]


def group():
    """Four runs that share a lockstep group: other seeds and friction, a link delay, a sensor
    fault, an actuator fault (the faults' times moved into the 3 s run)."""
    example_law()
    adverse = REPO / "scenarios" / "adverse"
    return [
        paper(*LAW, "seed=3", "uncertainty.friction.coulomb_n=0.6", "uncertainty.friction.static_n=0.9"),
        load_scenario(adverse / "link_delay.yaml", SHORT + LAW + ["seed=4", "faults.0.start_s=0.8", "faults.0.end_s=2.5",
                                                                   "faults.0.delay_s=0.05"]),
        load_scenario(adverse / "sensor_noise.yaml", SHORT + LAW + ["seed=5", "faults.0.start_s=0.5",
                                                                     "faults.0.std=0.002"]),
        load_scenario(adverse / "actuator_deadzone.yaml", SHORT + LAW + ["seed=6", "faults.0.start_s=1.0",
                                                                          "uncertainty.friction.coulomb_n=1.4"]),
    ]


@pytest.fixture(scope="module")
def alone_and_lockstep():
    from mjbench.batch.lockstep import Lockstep

    scenarios = group()
    return scenarios, [run_scenario(s) for s in scenarios], Lockstep(scenarios).run()


def test_runs_in_lockstep_are_each_run_alone_bit_for_bit(alone_and_lockstep):
    """Seeds, friction, a link delay, a sensor fault and an actuator fault stepped together give
    every run's series, law fields, metrics, events and end of run_scenario alone, bit for bit,
    and the outcome record a sweep's worker process writes."""
    from mjbench.sweep.outcome import finished_outcome

    scenarios, alone, together = alone_and_lockstep
    for s, a, b in zip(scenarios, alone, together):
        assert b.status == "completed" and b.steps == a.steps == 3000
        assert_same_series(a.series, b.series)
        assert a.metrics == b.metrics  # the metrics object: agents, events, ended, law
        assert [e.to_dict() for e in a.events] == [e.to_dict() for e in b.events]
        assert finished_outcome(a.metrics, a.ended, a.steps) == finished_outcome(b.metrics, b.metrics["ended"], b.steps)
    assert [[(e.kind, e.time_s, e.agent) for e in b.events] for b in together] == [
        [], [("fault_start", 0.8, "agent1->agent2"), ("fault_end", 2.5, "agent1->agent2")],
        [("fault_start", 0.5, "agent3/angle")], [("fault_start", 1.0, "agent3")]]
    # the runs differ from one another (the test would pass trivially if lockstep mixed them up identically)
    for b, c in zip(together, together[1:]):
        assert not np.array_equal(b.series.voltage_v, c.series.voltage_v)


def test_a_run_that_stops_is_dropped_while_the_others_go_on():
    """One run's monitor stops it early (on_failure: stop, a tight pendulum limit); it ends as it
    ends alone, and the others run to the end, as they do alone."""
    from mjbench.batch.lockstep import Lockstep

    scenarios = group()[:3]
    scenarios[1] = scenarios[1].model_copy(update={"safety": scenarios[1].safety.model_copy(
        update={"on_failure": "stop", "pendulum_limit_rad": 0.004})})
    together = Lockstep(scenarios).run()
    for s, b in zip(scenarios, together):
        a = run_scenario(s)
        assert_same_series(a.series, b.series)
        assert a.metrics == b.metrics and a.steps == b.steps
    assert together[1].status == "stopped" and 0.0 < together[1].time_s < 2.9
    assert together[1].steps < 3000 and together[0].steps == together[2].steps == 3000
    assert "pendulum_limit" in together[1].reason


class LockstepSpy(Law):
    """Records what it is handed for R runs; broadcasts its own cart reading plus its agent number
    (so every agent's messages differ), pushes its cart with 1 V and a small PD."""

    name = "lockstep_spy"
    vectorized = True
    seen: list = []

    def setup(self, context):
        self.context = context

    def step(self, inputs):
        LockstepSpy.seen.append((self.context, inputs))
        x = inputs.measurement
        return Command(1.0 - 2.0 * x[:, 0] - 0.5 * x[:, x.shape[1] // 2], x[:, 0] + (self.context.index + 1))


def _spied(scenarios, together: bool):
    from mjbench.batch.lockstep import Lockstep

    LockstepSpy.seen = []
    if together:
        Lockstep(scenarios, law=LockstepSpy).run()
    else:
        for s in scenarios:
            run_scenario(s, law=LockstepSpy)
    return list(LockstepSpy.seen)


def test_in_lockstep_a_law_is_handed_per_agent_its_own_readings_and_its_in_neighbours_messages_only():
    """The spy in lockstep: per agent, readings (R, n) read-only whose row r is run r's own
    readings of that agent (what the spy is handed alone, bit for bit), messages (R, n_in) from
    its in-neighbours only (the previous period's broadcasts), y0 only where it hears the leader."""
    scenarios = [s.model_copy(update={"duration": 0.3, "analysis": s.analysis.model_copy(update={"window_start_s": 0.0})})
                 for s in group()[:3]]
    R = len(scenarios)
    together = _spied(scenarios, True)
    alone = _spied(scenarios, False)
    ticks = 300
    assert len(together) == 3 * ticks and len(alone) == R * 3 * ticks
    for index, (context, inputs) in enumerate(together):
        n, nin = context.n_states, len(context.in_neighbours)
        assert inputs.measurement.shape == (R, n) and not inputs.measurement.flags.writeable
        assert inputs.neighbour_messages.shape == (R, nin)
        assert (inputs.leader_message is None) == (not context.hears_leader)
        tick, agent = divmod(index, 3)
        for r in range(R):
            own_context, own = alone[r * 3 * ticks + index]
            assert own_context.name == context.name and own.time_s == inputs.time_s
            assert np.array_equal(own.measurement[0], inputs.measurement[r])
            assert np.array_equal(own.neighbour_messages[0], inputs.neighbour_messages[r])
            if context.hears_leader:
                assert own.leader_message[0] == inputs.leader_message[r]
    by_tick = [{c.name: i for c, i in together[k * 3 : k * 3 + 3]} for k in range(ticks)]
    for earlier, later in zip(by_tick[:-1], by_tick[1:]):  # agent1 -> agent2 -> agent3, one period later
        assert np.array_equal(later["agent2"].neighbour_messages[:, 0], earlier["agent1"].measurement[:, 0] + 1)
        assert np.array_equal(later["agent3"].neighbour_messages[:, 0], earlier["agent2"].measurement[:, 0] + 2)
    assert np.abs(by_tick[-1]["agent3"].measurement[:, 0]).min() > 1e-3  # the carts moved
    assert not np.array_equal(*by_tick[-1]["agent2"].measurement[:2])  # runs 0 and 1 differ (their friction)


def test_the_vectorized_example_in_lockstep_is_the_plain_per_agent_law(alone_and_lockstep):
    """The example in lockstep against the plain per-agent version of the same law (Python floats),
    each run alone: the same trajectories bit for bit."""
    scenarios, _, together = alone_and_lockstep
    s = scenarios[0]
    plain = run_scenario(s, law=PlainPD(-5.0))
    assert_same_series(plain.series, together[0].series,
                       fields={f"agent{i}/{f}": f"agent{i}/{f}" for i in (1, 2, 3) for f in ("r_m", "z")})
    assert plain.metrics["agents"] == together[0].metrics["agents"]


@pytest.mark.parametrize("n", [1, 2, 4, 5, 8, 9, 17, 130])
def test_the_row_rule_s_operations_give_every_row_the_bits_it_gets_alone(n):
    """What docs/laws.md allows a vectorized law (elementwise numpy, np.tanh/np.exp/np.sqrt, sums
    over the last axis, on contiguous rows or on a column slice) gives row r of R rows exactly
    what it gives that row alone (R = 1), for R up to 33: so a law that keeps the row rule is
    bit for bit the same in lockstep and alone."""
    rng = np.random.default_rng(n)
    k = rng.standard_normal(n)
    X = rng.standard_normal((33, n + 3)) * 10.0 ** rng.integers(-3, 3, (33, n + 3))

    def law(x):
        e = np.tanh(x * k) + np.exp(-np.abs(x)) * np.sqrt(np.abs(x))
        return (k * x).sum(axis=-1) - np.sum(e * x, axis=-1) / (1.0 + np.abs(x[:, 0]))

    for R in (1, 2, 3, 7, 8, 16, 33):
        for x in (np.ascontiguousarray(X[:R, :n]), X[:R, 1 : n + 1]):
            together = law(x)
            for r in range(R):
                assert together[r] == law(x[r : r + 1])[0]


def test_lockstep_refuses_a_law_that_is_not_vectorized_and_runs_that_cannot_share_a_group():
    from mjbench.batch.lockstep import Lockstep
    from mjbench.errors import MjbenchInputError

    scenarios = group()[:2]
    with pytest.raises(MjbenchInputError, match=r"law 'consensus' is not vectorized"):
        Lockstep(scenarios, law="consensus")
    with pytest.raises(MjbenchInputError, match=r"law 'pd_plain' is not vectorized"):
        Lockstep(scenarios, law=PlainPD)
    other_clock = [scenarios[0], scenarios[1].model_copy(update={"control": scenarios[1].control.model_copy(
        update={"period_s": 0.002})})]
    with pytest.raises(MjbenchInputError, match=r"run 1 .*control.period_s = 0.002"):
        Lockstep(other_clock)
    ring = load_scenario(PAPER, SHORT + LAW + ["graph.preset=ring"])
    with pytest.raises(MjbenchInputError, match=r"run 1 .*agent 'agent1'.*in_neighbours"):
        Lockstep([scenarios[0], ring])
    settings = load_scenario(PAPER, SHORT + ["controller.law=pd_consensus", "controller.law_settings.integral_gain=-6"])
    with pytest.raises(MjbenchInputError, match=r"run 1 .*one law with one set of settings"):
        Lockstep([scenarios[0], settings])


# --- reachable from sweeps, suites and tune: mjbench.sweep.batched -----------------------------


def test_batch_groups_puts_runs_of_a_vectorized_law_in_lockstep_groups_and_their_outcomes_are_the_workers(
        alone_and_lockstep):
    """batch_groups(lockstep=True) groups the vectorized law's runs (not the thesis batch's, not a
    plain law's, not ``implementation: reference``) and run_batched hands over, run by run, the
    outcome execute_run records for each run alone."""
    from mjbench.sweep.batched import batch_groups, is_lockstep, run_groups
    from mjbench.sweep.executors import RunTask
    from mjbench.sweep.outcome import finished_outcome

    scenarios, alone, _ = alone_and_lockstep
    tasks = [RunTask(f"v{k}", s) for k, s in enumerate(scenarios)]
    thesis = [RunTask(f"t{k}", paper(f"seed={k}")) for k in range(2)]
    plain = [RunTask("c0", paper("controller.law=consensus")), RunTask("c1", paper("controller.law=consensus", "seed=2"))]
    reference = RunTask("r0", paper(*LAW, "controller.implementation=reference"))
    everything = [thesis[0], tasks[0], plain[0], tasks[1], reference, tasks[2], thesis[1], tasks[3], plain[1]]
    groups, rest = batch_groups(everything, rows=8, lockstep=True, lockstep_rows=3)
    assert [[t.run_id for t in g] for g in groups] == [["t0", "t1"], ["v0", "v1"], ["v2", "v3"]]
    assert [t.run_id for t in rest] == ["c0", "r0", "c1"]
    assert [is_lockstep(g) for g in groups] == [False, True, True]
    _, today = batch_groups(everything, rows=8)
    assert {t.run_id for t in today} == {"v0", "v1", "v2", "v3", "c0", "c1", "r0"}  # lockstep is asked for
    groups, rest = batch_groups(tasks, rows=8, thesis=False, lockstep=True)
    assert [[t.run_id for t in g] for g in groups] == [["v0", "v1", "v2", "v3"]] and rest == []
    outcomes = []
    assert run_groups(groups, outcomes.append, jobs=2) == []
    for outcome, a in zip(outcomes, alone):
        assert outcome["lockstep"] is True and outcome["batched"] == 4
        alone_outcome = finished_outcome(a.metrics, a.ended, a.steps)
        assert {k: outcome[k] for k in alone_outcome} == alone_outcome


def test_a_suite_s_run_tasks_steps_a_vectorized_law_in_lockstep_with_the_outcomes_of_each_run_alone(
        alone_and_lockstep):
    """What a suite, a sweep and tune's baseline call (``run_tasks(..., batch=False)``, the shared
    run loop): the vectorized law's runs go through lockstep by default, each with the outcome
    of the run alone; ``lockstep=False`` sends them to the worker processes."""
    from mjbench.sweep.executors import RunTask, run_tasks
    from mjbench.sweep.outcome import finished_outcome

    scenarios, alone, _ = alone_and_lockstep
    tasks = [RunTask(f"v{k}", s) for k, s in enumerate(scenarios)]
    outcomes = []
    run_tasks(tasks, outcomes.append, jobs=1, batch=False)
    assert sorted(o["run_id"] for o in outcomes) == [t.run_id for t in tasks]
    by_id = {o["run_id"]: o for o in outcomes}
    for task, a in zip(tasks, alone):
        outcome = by_id[task.run_id]
        assert outcome.get("lockstep") is True
        alone_outcome = finished_outcome(a.metrics, a.ended, a.steps)
        assert {k: outcome[k] for k in alone_outcome} == alone_outcome
    plain = []
    run_tasks(tasks[:1], plain.append, jobs=1, batch=False, lockstep=False)
    assert "lockstep" not in plain[0]


class Raises(Law):
    name = "raises"
    vectorized = True

    def step(self, inputs):
        if inputs.time_s > 0.05:
            raise RuntimeError("a bug")
        return Command(0.0, 0.0)


def test_a_lockstep_group_whose_law_raises_goes_to_the_worker_processes():
    from mjbench.batch.lockstep import Lockstep
    from mjbench.laws.registry import register_law
    from mjbench.sweep.batched import batch_groups, run_batched
    from mjbench.sweep.executors import RunTask

    register_law(Raises, source="tests/test_lockstep.py")
    tasks = [RunTask(f"x{k}", paper("controller.law=raises", f"seed={k}")) for k in range(2)]
    with pytest.raises(LawError, match=r"law 'raises', agent 'agent1', t = 0.051 s: step\(\) for 2 runs.*a bug"):
        Lockstep([t.scenario for t in tasks]).run()
    groups, rest = batch_groups(tasks, thesis=False, lockstep=True)
    assert len(groups) == 1 and rest == []
    handed = []
    assert run_batched(groups[0], handed.append, nthread=1) == tasks and handed == []


def test_the_python_law_bench_runs_the_suite_s_runs_and_compares_records_timing_aside():
    """``mjbench bench --python-law`` measures the thesis suite's paper and friction_high runs at
    its first 4 test seeds, and checks that the lockstep arm's records are the alone arm's (timing
    and provenance aside; the equality itself is tested above, through run_batched)."""
    from mjbench.pipeline_bench import _same_records, python_law_runs

    example_law()
    runs = python_law_runs("pd_consensus", duration_s=12.0, seeds=4)
    assert [r.run_id for r in runs] == [f"{name}__pd_consensus__s{seed}" for name in ("paper", "friction_high")
                                        for seed in (10, 11, 12, 13)]
    assert {r.scenario.duration for r in runs} == {12.0} and len({r.scenario.model_dump_json() for r in runs}) == 8
    record = {"run_id": "a", "status": "ok", "metrics": {"x": 1.0}, "wall_time_s": 1.0}
    assert _same_records([record], [{**record, "wall_time_s": 2.0, "lockstep": True}])
    assert not _same_records([record], [{**record, "metrics": {"x": 1.0 + 1e-16 * 3}}])


def test_bench_takes_python_law_and_formats_its_report():
    import argparse

    from mjbench.bench import register_bench_command
    from mjbench.pipeline_bench import format_python_law

    parser = argparse.ArgumentParser()
    register_bench_command(parser.add_subparsers(dest="command"))
    assert parser.parse_args(["bench"]).python_law is None
    assert parser.parse_args(["bench", "--python-law"]).python_law == ""  # the shipped example
    args = parser.parse_args(["bench", "--python-law", "my_law.py", "--jobs", "3"])
    assert args.python_law == "my_law.py" and args.jobs == 3
    report = {"runs": 8, "scenarios": ["paper", "friction_high"], "seeds": 4, "duration_s": 60.0, "jobs": 2,
              "rounds": 1, "law": "pd_consensus", "best_wall_s": {"compiled": 10.0, "lockstep": 15.0, "plain": 90.0},
              "lockstep_groups": 1, "lockstep_left_to_workers": 0, "same_outcomes": True}
    text = format_python_law(report)
    assert "1.50x" in text and "9.00x" in text and "lockstep outcomes = alone: True" in text


def test_runs_behind_the_safety_filter_in_lockstep_are_each_run_alone():
    """The CBF filter (tight margins: it acts) in a lockstep group of the vectorized example: each
    run's series, events and metrics (safety_filter included) are run_scenario's alone."""
    from mjbench.batch.lockstep import Lockstep

    example_law()
    tight = ["safety.filter.kind=cbf", "safety.filter.end_margin_m=0.15", "safety.filter.spacing_m=0.19",
             "safety.filter.range_sensor={}"]
    scenarios = [paper(*LAW, *tight), paper(*LAW, *tight, "seed=2", "safety.filter.class_k_gain_per_s=1")]
    alone = [run_scenario(s) for s in scenarios]
    together = Lockstep(scenarios).run()
    for a, b in zip(alone, together):
        assert_same_series(a.series, b.series)
        assert a.metrics == b.metrics and a.metrics["safety_filter"]["interventions_episodes"] >= 1
        assert [e.to_dict() for e in a.events] == [e.to_dict() for e in b.events]
