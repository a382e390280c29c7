"""What a user waits for: the whole ``mjbench run`` and ``mjbench compare`` against raw MuJoCo
stepping of the same plant (``mjbench bench --pipeline``).

Measured in one process, as ratios (these machines are shared and noisy; compare only numbers
taken together). The denominator is **one raw step of the same trajectory**:

* ``raw_rollout_us``: one step of the scenario's compiled plant in ``mujoco.rollout.rollout``
  (no controller, no Python per step), open loop with the voltages the controller applied in a
  run of the same scenario, so that the carts move, slip, stick and touch as they do in the run.
  This is the fair comparison: MuJoCo's cost per step depends on the state (sliding or stuck
  LuGre bristles, the constraint solver's iterations, contacts), and a zero-input rollout
  (``raw_zero_us``, also reported) keeps the carts at rest, which is a cheaper step than the
  run's (the earlier speed issue's 2.15-2.6x was against that one and against whole processes).
  ``raw_arm_s`` = raw_rollout_us x the steps of the scenario's full duration: one arm.

CPU time of this process (``time.process_time``: less sensitive to the other tenants of a
shared machine) for the in-process loops, wall time for the commands and for the logged loop
(whose writer thread runs beside the stepping: its overlap shows only in wall time):

* ``loop_us`` / ``logged_loop_us`` (CPU) and ``logged_loop_wall_us``: the marginal cost per
  step of :func:`run_scenario` with the scenario's controller and run monitor, without and
  with the MCAP run log (:class:`~mjbench.io.mcap_log.McapSink`): (t(D2) - t(D1)) /
  (steps(D2) - steps(D1)), so start-up and the last chunk cancel out;
* ``command_us``: the same marginal cost of the whole command (``mjbench run`` in a
  subprocess: start-up, run, log, metrics, time series and figures);
* ``compare_s``: ``mjbench compare`` of the scenario as written (both arms, logs, figures and
  the report page), the best of ``repeat``; ``compare_ratio`` = compare_s / raw_arm_s;
* ``help_s``: ``mjbench --help``; ``first_step_s``: from the command's start to its first
  physics step (the ``MJBENCH_TRACE_START`` hook of :mod:`mjbench.runner`);
* ``figures_s``: a D2 run's figures as ``mjbench run`` draws them (two processes);
  ``comparison_figures_s``: every figure of the comparison (both arms' sets and the side by
  side one) as ``mjbench compare`` draws them; ``log_bytes_per_s`` and ``log_arm_mb``: the
  log's size per simulated second, and the adaptation-on arm's log of the comparison.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _applied_voltages(scenario, steps: int):
    """(steps, nu) the voltages the scenario's controller applied at each step of a run."""
    import numpy as np

    from mjbench.runner import run_scenario

    period = scenario.control.period_s
    run = scenario.model_copy(update={"duration": steps * scenario.physics.timestep_s,
                                      "outputs": scenario.outputs.model_copy(update={"record_period_s": period})})
    series = run_scenario(run, progress=False).series
    per_tick = series.voltage_v  # (ticks, N) in the agents' order = the actuators' order of the builder
    substeps = max(1, int(round(period / scenario.physics.timestep_s)))
    return np.repeat(per_tick, substeps, axis=0)[:steps]


def _raw_rollout_us(scenario, steps: int, repeat: int, *, zero: bool = False) -> float:
    """us per step of ``mujoco.rollout`` on the scenario's plant, open loop with the voltages its
    controller applied in a run (so the plant moves, slips and sticks as in the run); ``zero``:
    with no voltage at all (the carts at rest)."""
    import mujoco
    import numpy as np
    from mujoco import rollout

    from mjbench.platform.builder import build_plant
    from mjbench.scenario.parts import plant_parts

    plant = build_plant(plant_parts(scenario))
    model, data = plant.model, plant.make_data()
    state = np.zeros(mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_FULLPHYSICS))
    mujoco.mj_getState(model, data, state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    voltages = _applied_voltages(scenario, steps)
    control = np.zeros((1, voltages.shape[0], model.nu))
    for k, cart in enumerate(plant.carts):
        control[0, :, cart.actuator] = 0.0 if zero else voltages[:, k]
    best = float("inf")
    with rollout.Rollout(nthread=0) as runner:
        for _ in range(repeat):
            start = time.process_time()
            runner.rollout(model, data, state[None, :], control)
            best = min(best, time.process_time() - start)
    return best / voltages.shape[0] * 1e6


def _loop_wall(scenario, duration: float, logged: bool, folder: Path, clock=time.process_time) -> tuple[float, int]:
    from mjbench.io.mcap_log import McapSink
    from mjbench.runner import run_scenario

    run = scenario.model_copy(update={"duration": duration})
    sinks = (McapSink(folder / f"run_{duration:g}.mcap"),) if logged else ()
    start = clock()
    result = run_scenario(run, progress=False, sinks=sinks)
    return clock() - start, result.steps


def _marginal_us(measure, short: float, long: float, repeat: int) -> float:
    """min over rounds of (wall(long) - wall(short)) / (steps(long) - steps(short)), in us."""
    best = float("inf")
    for _ in range(repeat):
        w1, s1 = measure(short)
        w2, s2 = measure(long)
        best = min(best, (w2 - w1) / (s2 - s1) * 1e6)
    return best


def _command(args: list[str], env: dict | None = None) -> tuple[float, subprocess.CompletedProcess]:
    start = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "mjbench.cli", *args], capture_output=True, text=True,
                          env={**os.environ, **(env or {})})
    wall = time.perf_counter() - start
    if done.returncode != 0:
        raise RuntimeError(f"mjbench {' '.join(args)} failed: {done.stderr.strip()[-500:]}")
    return wall, done


def bench_pipeline(scenario_path: str, overrides: tuple[str, ...] = (), *, short_s: float = 20.0, long_s: float = 80.0,
                   repeat: int = 3, compare: bool = True, progress=print) -> dict:
    """Every measurement of the module docstring for the scenario; returns the JSON-ready results."""
    from mjbench.scenario import load_scenario

    full = load_scenario(scenario_path, list(overrides))
    scenario = load_scenario(scenario_path, list(overrides) + [f"duration={long_s}"])
    steps = int(round(scenario.duration / scenario.physics.timestep_s))
    report = {"scenario": str(scenario_path), "overrides": list(overrides), "short_s": short_s, "long_s": long_s,
              "repeat": repeat, "duration_s": full.duration}
    progress("raw mujoco.rollout ...")
    report["raw_rollout_us"] = _raw_rollout_us(scenario, min(steps, 20000), repeat)
    report["raw_zero_us"] = _raw_rollout_us(scenario, min(steps, 20000), repeat, zero=True)
    report["raw_arm_s"] = report["raw_rollout_us"] * 1e-6 * int(round(full.duration / full.physics.timestep_s))
    with tempfile.TemporaryDirectory() as folder:
        tmp = Path(folder)
        progress("run loop without and with the log ...")
        report["loop_us"] = _marginal_us(lambda d: _loop_wall(scenario, d, False, tmp), short_s, long_s, repeat)
        report["logged_loop_us"] = _marginal_us(lambda d: _loop_wall(scenario, d, True, tmp), short_s, long_s, repeat)
        report["logged_loop_wall_us"] = _marginal_us(lambda d: _loop_wall(scenario, d, True, tmp, clock=time.perf_counter),
                                                     short_s, long_s, repeat)
        progress("the whole command ...")
        sets = [item for o in overrides for item in ("--set", o)]

        def command(duration):
            out = tmp / f"cmd_{duration:g}"
            wall, done = _command(["run", scenario_path, *sets, "--set", f"duration={duration}", "--out", str(out)])
            return wall, int(round(duration / scenario.physics.timestep_s))

        report["command_us"] = _marginal_us(command, short_s, long_s, repeat)
        log = tmp / f"cmd_{long_s:g}" / "run.mcap"
        report["log_bytes_per_s"] = log.stat().st_size / long_s if log.exists() else None
        report["help_s"] = min(_command(["--help"])[0] for _ in range(max(3, repeat)))
        firsts = []
        for _ in range(max(3, repeat)):
            start = time.time()
            _, done = _command(["run", scenario_path, *sets, "--set", f"duration={short_s}", "--out", str(tmp / "first")],
                               env={"MJBENCH_TRACE_START": "1"})
            marks = [line for line in done.stderr.splitlines() if line.startswith("mjbench-trace first-step ")]
            if marks:
                firsts.append(float(marks[0].split()[-1]) - start)
        report["first_step_s"] = min(firsts) if firsts else None
        from mjbench.io.figures import _pyplot
        from mjbench.io.logged import figure_jobs
        from mjbench.io.report import write_run_figures
        from mjbench.sim.metrics import TimeSeries

        series = TimeSeries.load(tmp / f"cmd_{long_s:g}" / "timeseries.npz")
        _pyplot()  # imported first: `mjbench run` imports it while the run steps
        report["figures_s"] = _best(repeat, lambda: write_run_figures(tmp / "figures", {"run": series}, scenario,
                                                                      jobs=figure_jobs()))
        report["figures_samples"] = int(series.time_s.size)
        if compare:
            progress(f"the whole comparison ({full.duration:g} s arms) ...")
            walls = []
            for k in range(repeat):
                out = tmp / f"compare_{k}"
                walls.append(_command(["compare", scenario_path, *sets, "--out", str(out)])[0])
            report["compare_s"] = min(walls)
            report["compare_ratio"] = report["compare_s"] / report["raw_arm_s"]
            report["comparison_figures"] = len(list((tmp / "compare_0").rglob("*.png")))
            arm = tmp / "compare_0" / "adaptive_on" / "run.mcap"
            report["log_arm_mb"] = arm.stat().st_size / 1e6 if arm.exists() else None
            report["comparison_figures_s"] = _best(repeat, lambda: _comparison_figures_again(tmp / "compare_0"))
            report["side_by_side_figures_s"] = _best(repeat, lambda: _comparison_figures_again(tmp / "compare_0",
                                                                                                 side_by_side=True))
    raw = report["raw_rollout_us"]
    report["ratios"] = {key: report[key] / raw for key in ("loop_us", "logged_loop_us", "logged_loop_wall_us", "command_us")}
    report["ratios"]["raw_zero"] = report["raw_zero_us"] / raw
    return report


def _best(repeat: int, work) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        work()
        times.append(time.perf_counter() - start)
    return min(times)


def _comparison_figures_again(folder: Path, *, side_by_side: bool = False) -> None:
    """Every figure of a comparison folder drawn again (as ``mjbench compare`` draws them, from
    its arms' time series and metrics), into FOLDER/again; ``side_by_side``: only the side-by-side
    set (OUT/figures, both arms in each figure, without rms_bars.png)."""
    import json

    from mjbench.io.logged import _comparison_figures
    from mjbench.runner import RunResult
    from mjbench.scenario import load_scenario
    from mjbench.sim.metrics import TimeSeries

    results = {}
    for arm in ("adaptive_off", "adaptive_on"):
        scenario = load_scenario(folder / arm / "scenario.yaml")
        metrics = json.loads((folder / arm / "metrics.json").read_text())
        results[arm] = RunResult(scenario, TimeSeries.load(folder / arm / "timeseries.npz"), metrics, {}, 0.0, 0)
    if not side_by_side:
        _comparison_figures(folder / "again", results)
        return
    from mjbench.io.logged import figure_jobs
    from mjbench.io.report import figure_events, write_run_figures

    write_run_figures(folder / "again_side", {arm: r.series for arm, r in results.items()}, scenario,
                      {arm: figure_events(r.metrics) for arm, r in results.items()}, jobs=figure_jobs())


def format_pipeline(report: dict) -> str:
    raw = report["raw_rollout_us"]
    lines = [f"whole run, {report['scenario']} (marginal cost per 1 ms step, {report['short_s']:g} s against "
             f"{report['long_s']:g} s runs; best of {report['repeat']})",
             f"  raw mujoco.rollout step, the run's voltages {raw:8.1f} us   1.00x  (the fair denominator)",
             f"  raw mujoco.rollout step, zero input         {report['raw_zero_us']:8.1f} us {report['raw_zero_us'] / raw:6.2f}x"]
    for key, label in (("loop_us", "run loop, controller + monitor (CPU)"), ("logged_loop_us", "  ... with the MCAP log (CPU)"),
                       ("logged_loop_wall_us", "  ... with the MCAP log (wall)"),
                       ("command_us", "whole `mjbench run` command (wall)")):
        lines.append(f"  {label:<43} {report[key]:8.1f} us {report[key] / raw:6.2f}x")
    if report.get("log_bytes_per_s"):
        lines.append(f"  log size                                    {report['log_bytes_per_s'] / 1e3:8.1f} kB per simulated second")
    lines.append(f"  mjbench --help                              {report['help_s']:8.3f} s")
    if report.get("first_step_s") is not None:
        lines.append(f"  command start -> first step                 {report['first_step_s']:8.3f} s")
    lines.append(f"  figures of a {report['long_s']:g} s run                       {report['figures_s']:8.3f} s "
                 f"({report['figures_samples']} samples)")
    if report.get("compare_s") is not None:
        lines.append(f"whole comparison, two {report['duration_s']:g} s arms (wall)")
        lines.append(f"  one raw arm (raw step x its steps)          {report['raw_arm_s']:8.2f} s   1.00x")
        lines.append(f"  `mjbench compare` (logs, figures, page)     {report['compare_s']:8.2f} s {report['compare_ratio']:6.2f}x")
        lines.append(f"  its {report.get('comparison_figures', 22)} figures drawn again (both arms' and the side-by-side set) "
                     f"{report['comparison_figures_s']:6.3f} s")
        lines.append(f"  the side-by-side set alone                  {report['side_by_side_figures_s']:8.3f} s")
        if report.get("log_arm_mb") is not None:
            lines.append(f"  the adaptation-on arm's log                 {report['log_arm_mb']:8.1f} MB")
    return "\n".join(lines)


# --- a user's Python law in a suite (``mjbench bench --python-law``) --------------------------

EXAMPLE_LAW = Path(__file__).resolve().parents[1] / "examples" / "laws" / "pd_consensus.py"
PYTHON_LAW_SCENARIOS = ("paper", "friction_high")  # from scenarios/suites/thesis.yaml's test split


def python_law_runs(law: str, *, duration_s: float, seeds: int, scenarios=PYTHON_LAW_SCENARIOS) -> list:
    """The suite's runs of ``scenarios`` (scenarios/suites/thesis.yaml, test split: its seeds'
    initial angles and fault streams) for the first ``seeds`` seeds, with ``law`` at its defaults,
    ``duration_s`` long: RunTasks for :func:`mjbench.sweep.executors.run_tasks`."""
    from mjbench.resources import resolve_input_path
    from mjbench.suite.plan import load_suite_plan
    from mjbench.sweep.executors import RunTask

    # a suite plan holds its baseline arm (adaptive_off); only ``law``'s runs are kept
    plan = load_suite_plan(resolve_input_path("suites/thesis", what="suite"), "test", arms=["adaptive_off", law])
    chosen = [r for r in plan.runs if r.scenario_name in scenarios and r.seed in plan.seeds[:seeds] and r.law == law]
    return [RunTask(r.run_id, type(r.scenario).model_validate({**r.scenario.model_dump(), "duration": duration_s}))
            for r in chosen]


def bench_python_law(plugin: str | Path | None = None, *, duration_s: float = 60.0, seeds: int = 4, jobs: int = 2,
                     rounds: int = 1, progress=print) -> dict:
    """Wall time of a suite-like set of runs (:func:`python_law_runs`: 2 scenarios x ``seeds``
    seeds x ``duration_s``) three ways, interleaved in each round, on ``jobs`` worker processes:

    * ``compiled``: the built-in ``consensus`` law (the compiled kernel) as a suite runs it today
      (``run_tasks(..., batch=False, lockstep=False)``: ``jobs`` worker processes);
    * ``lockstep``: the plugin's vectorized law (default examples/laws/pd_consensus.py) through
      :func:`mjbench.sweep.batched.batch_groups` ``(lockstep=True)`` and
      :func:`~mjbench.sweep.batched.run_groups` (one lockstep group, in this process), what is
      left in the worker processes;
    * ``plain``: the same law on today's path, each run alone in the worker processes (the
      reference dispatcher, R = 1).

    The lockstep and plain outcomes are compared (the same records but for timing). Returns
    the JSON-ready results; ``ratio_lockstep_to_compiled`` is the issue's target (< 2)."""
    from mjbench.errors import MjbenchInputError
    from mjbench.laws.registry import get_law, load_plugins
    from mjbench.laws.vectorized import is_vectorized
    from mjbench.sweep.batched import batch_groups, run_groups
    from mjbench.sweep.executors import run_tasks

    plugin = Path(plugin) if plugin is not None else EXAMPLE_LAW
    if not plugin.is_file():
        raise MjbenchInputError(f"--python-law {plugin}: no such file; give the path of a plugin with a vectorized law "
                                "(examples/laws/pd_consensus.py in a source checkout)")
    names = [n for n in load_plugins([str(plugin)]) if is_vectorized(get_law(n))]
    if not names:
        raise MjbenchInputError(f"--python-law {plugin}: defines no vectorized law (vectorized = True; docs/laws.md)")
    law = names[0]
    compiled = python_law_runs("consensus", duration_s=duration_s, seeds=seeds)
    python = python_law_runs(law, duration_s=duration_s, seeds=seeds)

    def workers(tasks):
        outcomes = []
        run_tasks(tasks, outcomes.append, jobs=jobs, batch=False, lockstep=False)
        return outcomes

    def lockstep(tasks):
        outcomes = []
        groups, rest = batch_groups(tasks, thesis=False, lockstep=True)
        rest += run_groups(groups, outcomes.append, jobs=jobs)
        if rest:
            run_tasks(rest, outcomes.append, jobs=jobs, batch=False, lockstep=False)
        return outcomes, len(groups), len(rest)

    walls: dict[str, list[float]] = {"compiled": [], "lockstep": [], "plain": []}
    same = True
    for k in range(rounds):
        for key in walls:
            progress(f"round {k + 1}/{rounds}: {key} ({len(python)} runs of {duration_s:g} s, {jobs} workers) ...")
            start = time.perf_counter()
            if key == "compiled":
                workers(compiled)
            elif key == "lockstep":
                stepped, n_groups, n_rest = lockstep(python)
            else:
                alone = workers(python)
            walls[key].append(time.perf_counter() - start)
        same = same and _same_records(stepped, alone)
    best = {key: min(values) for key, values in walls.items()}
    return {"law": law, "plugin": str(plugin), "runs": len(python), "duration_s": duration_s, "jobs": jobs,
            "scenarios": list(PYTHON_LAW_SCENARIOS), "seeds": seeds, "rounds": rounds, "wall_s": walls, "best_wall_s": best,
            "lockstep_groups": n_groups, "lockstep_left_to_workers": n_rest, "same_outcomes": same,
            "ratio_lockstep_to_compiled": best["lockstep"] / best["compiled"],
            "ratio_plain_to_compiled": best["plain"] / best["compiled"]}


def _same_records(a: list, b: list) -> bool:
    """Whether two lists of run outcomes hold the same records, timing and provenance aside."""
    skip = {"started_at", "host", "pid", "wall_time_s", "batched", "lockstep"}
    key = lambda outcome: outcome["run_id"]  # noqa: E731
    return [{k: v for k, v in o.items() if k not in skip} for o in sorted(a, key=key)] == \
        [{k: v for k, v in o.items() if k not in skip} for o in sorted(b, key=key)]


def format_python_law(report: dict) -> str:
    best = report["best_wall_s"]
    lines = [f"a Python law in a suite: {report['runs']} runs ({', '.join(report['scenarios'])} x {report['seeds']} seeds) "
             f"of {report['duration_s']:g} s, {report['jobs']} workers, best of {report['rounds']} (wall s)"]
    for key, label in (("compiled", "compiled consensus, worker processes"),
                       ("lockstep", f"{report['law']} vectorized, lockstep"),
                       ("plain", f"{report['law']} alone, worker processes")):
        lines.append(f"  {label:<40} {best[key]:8.1f} s {best[key] / best['compiled']:6.2f}x")
    lines.append(f"  lockstep groups {report['lockstep_groups']}, runs left to the workers "
                 f"{report['lockstep_left_to_workers']}; lockstep outcomes = alone: {report['same_outcomes']}")
    return "\n".join(lines)


__all__ = ["bench_pipeline", "bench_python_law", "format_pipeline", "format_python_law", "python_law_runs"]
