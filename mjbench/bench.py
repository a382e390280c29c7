"""``mjbench bench``: what a physics step costs, with and without the controller.

Everything is measured in one process on the plant compiled from one scenario (default
``scenarios/paper.yaml``, with the adaptation on and the leader moving from t = 0 so the
timed steps exercise the whole law):

* ``raw_rollout``: ``mujoco.rollout`` with zero control (the yardstick: every ratio is to it);
* ``raw_mj_step``: ``mujoco.mj_step(m, d, nstep)``, zero control, no callback;
* ``replay_rollout``: ``mujoco.rollout`` replaying the closed loop's voltages (the same
  physics work as the closed loop, without the controller);
* ``python_loop``: a plain per-step Python loop (``d.ctrl[:] = 0; mj_step``);
* ``dm_control_env``: ``dm_control`` Environment of the same plant, ``env.step(zeros)``;
* ``reference_*``: the readable reference controller (Python ``mjcb_control``);
* ``fast_*``: the compiled controller (C ``mjcb_control``): logging off, logging into C
  buffers, and the runner's own loop shape (one ``mj_step`` per Python iteration with the
  Python :class:`~mjbench.sim.recorder.Recorder` on the ``on_tick`` hook); and the compiled
  ``consensus`` and ``learned`` laws, logging off (their difference: the residual MLP in C);
* ``python_law`` (:func:`bench_python_laws`): what a law written in Python costs, run by the
  Python dispatcher (:class:`~mjbench.sim.dispatcher.NetworkDispatcher`): the dispatcher's own
  overhead (a :class:`TrivialLaw` returning ``Command(0.0, 0.0)``, minus ``mj_step`` of the
  same, bit-identical, physics) and an example law's own cost (:class:`ExamplePDLaw`, a PD
  towards the neighbours' average, minus a replay of its own voltages through the dispatcher:
  the same physics and dispatcher work); also the same law written the plain numpy way, and the
  ``learned`` law's reference step (consensus + the residual MLP, shipped weights);
* ``batch``: ``mujoco.batch`` of ``--nsim`` runs, raw (zero control) against the controlled
  Monte Carlo batch (:mod:`mjbench.batch`);
* scaling with the number of carts (``--carts``) and of simulations (``--sims``).

Each measurement is repeated ``--repeat`` times; the JSON keeps every repeat and reports the
minimum (the least disturbed by other processes) and the median. No test asserts on these
numbers: they are a measurement, written to ``--out`` (JSON) and optionally plotted.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import mujoco
import numpy as np

from mjbench.laws.api import Command, Law
from mjbench.sim.blas import limit_blas_threads

BENCH_OVERRIDES = ("adaptation.mode=on", "leader.command.start_s=0.0", "analysis.window_start_s=0.0")


class _Clock:
    """Wall-clock and process CPU time of a block (``with _Clock() as c: ...; c.wall, c.cpu``)."""

    def __enter__(self):
        self._wall, self._cpu = time.perf_counter(), time.process_time()
        return self

    def __exit__(self, *exc):
        self.wall = time.perf_counter() - self._wall
        self.cpu = time.process_time() - self._cpu
        return False


def _round_robin(measurements: dict, repeat: int) -> dict:
    """Time ``{name: (function, steps)}`` in ``repeat`` rounds, each round running every function once.

    Each function does its set-up, times its stepping with a :class:`_Clock` and returns it.
    Interleaving spreads a burst of load from other processes over all measurements alike;
    the minimum over the rounds is the least disturbed value. Both wall-clock and CPU time
    (``time.process_time``, all threads of this process) are kept: on a shared machine the
    CPU time is the steadier measure of what a step costs.
    """
    wall: dict[str, list[float]] = {name: [] for name in measurements}
    cpu: dict[str, list[float]] = {name: [] for name in measurements}
    for _ in range(repeat):
        for name, (function, per) in measurements.items():
            clock = function()
            wall[name].append(clock.wall / per * 1e6)
            cpu[name].append(clock.cpu / per * 1e6)
    return {
        name: {
            "us_per_step": min(wall[name]),
            "us_per_step_median": statistics.median(wall[name]),
            "cpu_us_per_step": min(cpu[name]),
            "cpu_us_per_step_median": statistics.median(cpu[name]),
            "repeats_us": wall[name],
            "repeats_cpu_us": cpu[name],
        }
        for name in measurements
    }


def _prepare(scenario):
    from mjbench.scenario.parts import communication_graph, plant_parts
    from mjbench.platform.builder import build_plant
    from mjbench.sim.dispatcher import AdaptationSchedule

    plant = build_plant(plant_parts(scenario))
    graph = communication_graph(scenario)
    schedule = AdaptationSchedule(scenario.adaptation.mode, scenario.adaptation.switch_time_s)
    return plant, graph, schedule


def _dispatcher(kind, scenario, plant, graph, schedule, law=None):
    """The thesis law's bare agents (``law`` None) or ``law``'s laws under the fast or reference dispatcher."""
    from mjbench.control.network_setup import make_agents
    from mjbench.scenario.parts import gain_settings, plant_parts
    from mjbench.fast.dispatcher import FastNetworkDispatcher
    from mjbench.laws.build import make_laws
    from mjbench.sim.dispatcher import NetworkDispatcher

    cls = FastNetworkDispatcher if kind == "fast" else NetworkDispatcher
    agents = make_agents(plant_parts(scenario), gain_settings(scenario)) if law is None else make_laws(scenario, law)
    return cls(scenario, plant, graph, agents, schedule)


def bench_single(scenario, steps: int, repeat: int, reference_steps: int, *, dm_control: bool = True) -> dict:
    """Per-step costs of one simulation (see the module docstring), in microseconds."""
    from mujoco import rollout

    from mjbench.sim.callbacks import control_callback
    from mjbench.sim.recorder import Recorder

    plant, graph, schedule = _prepare(scenario)
    model = plant.model
    record_every = scenario.record_every
    chunk = max(1, int(round(0.1 / scenario.physics.timestep_s)))
    results: dict = {}
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    data0 = plant.make_data()
    initial = np.zeros((1, mujoco.mj_stateSize(model, spec)))
    mujoco.mj_getState(model, data0, initial[0], spec)
    zeros = np.zeros((1, steps, model.nu))

    def raw_rollout():
        d = plant.make_data()
        with _Clock() as clock:
            rollout.rollout(model, d, initial, zeros)
        return clock

    def raw_mj_step():
        d = plant.make_data()
        with _Clock() as clock:
            mujoco.mj_step(model, d, nstep=steps)
        return clock

    def python_loop():
        d = plant.make_data()
        step = mujoco.mj_step
        with _Clock() as clock:
            for _ in range(steps):
                d.ctrl[:] = 0.0
                step(model, d)
        return clock

    plan = {"raw_rollout": (raw_rollout, steps), "raw_mj_step": (raw_mj_step, steps), "python_loop": (python_loop, steps)}

    if dm_control:
        try:
            from mjbench.envs.dm_env_platform import load

            env = load(scenario)
            action = np.zeros(env.action_spec().shape)
            env_steps = max(1, min(steps, 5000) // scenario.control_substeps)

            def dm_env_loop():
                env.reset()
                with _Clock() as clock:
                    for _ in range(env_steps):
                        env.step(action)
                return clock

            plan["dm_control_env"] = (dm_env_loop, env_steps * scenario.control_substeps)
        except Exception as error:  # noqa: BLE001 - optional reference point
            results["dm_control_env"] = {"error": f"{type(error).__name__}: {error}"}

    def closed_loop(kind, n, *, log, python_loop_shape, keep_ctrl=None, law=None):
        dispatcher = _dispatcher(kind, scenario, plant, graph, schedule, law)
        d = plant.make_data()
        dispatcher.start(d)
        n_ticks = n // scenario.control_substeps
        if log == "python":
            recorder = Recorder(plant, dispatcher.names, n_ticks, record_every, d)
            dispatcher.on_tick = recorder
        elif log == "c":
            dispatcher.attach_log(n_ticks // record_every + 1, record_every)
        step = mujoco.mj_step
        with control_callback(dispatcher), _Clock() as clock:
            if python_loop_shape:
                if keep_ctrl is None:
                    for i in range(n):
                        step(model, d)
                        if (i + 1) % chunk == 0 and not np.isfinite(d.qpos).all():
                            break
                else:
                    for i in range(n):
                        step(model, d)
                        keep_ctrl[i] = d.ctrl
            else:
                done = 0
                while done < n:
                    k = min(chunk, n - done)
                    step(model, d, nstep=k)
                    done += k
                    if not np.isfinite(d.qpos).all():
                        break
        return clock

    # the closed loop's own voltages, replayed without the controller: the same physics work
    # (rollout sets control k before step k; the callback sets it inside step k: the same inputs)
    ctrl = np.zeros((steps, model.nu))
    closed_loop("fast", steps, log=None, python_loop_shape=True, keep_ctrl=ctrl)
    replay = ctrl[None, :, :]

    def replay_rollout():
        d = plant.make_data()
        with _Clock() as clock:
            rollout.rollout(model, d, initial, replay)
        return clock

    plan["replay_rollout"] = (replay_rollout, steps)
    plan["reference_logging_off"] = (
        lambda: closed_loop("reference", reference_steps, log=None, python_loop_shape=True), reference_steps
    )
    plan["reference_logging_on"] = (
        lambda: closed_loop("reference", reference_steps, log="python", python_loop_shape=True), reference_steps
    )
    plan["fast_logging_off"] = (lambda: closed_loop("fast", steps, log=None, python_loop_shape=False), steps)
    plan["fast_logging_on"] = (lambda: closed_loop("fast", steps, log="c", python_loop_shape=False), steps)
    plan["fast_runner_loop_python_recorder"] = (
        lambda: closed_loop("fast", steps, log="python", python_loop_shape=True), steps
    )
    # the learned law's kernel (L_LEARNED: consensus + the residual MLP) beside the consensus kernel
    # it adds to: fast_learned - fast_consensus is the MLP's cost (nearly the same physics)
    for key, law in (("fast_consensus_logging_off", "consensus"), ("fast_learned_logging_off", "learned")):
        plan[key] = (lambda law=law: closed_loop("fast", steps, log=None, python_loop_shape=False, law=law), steps)
    results.update(_round_robin(plan, repeat))
    for entry in results.values():
        if "us_per_step" in entry:
            for key, prefix in (("us_per_step", ""), ("cpu_us_per_step", "cpu_")):
                entry[f"{prefix}ratio_to_raw"] = entry[key] / results["raw_rollout"][key]
                entry[f"{prefix}ratio_to_replay"] = entry[key] / results["replay_rollout"][key]
    return results


class TrivialLaw(Law):
    """Zero volts, zero message: a run with it costs the physics plus the dispatcher's own work."""

    name = "bench_trivial"
    summary = "benchmark: returns Command(0.0, 0.0)"

    def step(self, inputs):
        return Command(0.0, 0.0)


class ExamplePDLaw(Law):
    """A small realistic law, written to be cheap in Python (docs/performance.md): each agent
    broadcasts its cart position y and steers towards the weighted average of what it hears,

        r = (sum_j a_ij y_j + k_i y0) / (sum_j a_ij + k_i),    u = -k1 (y - r) - k2 ydot.

    Everything that does not change is worked out in ``setup``; a step is Python float
    arithmetic (``x.item(i)`` reads a reading as a float), no numpy call.
    """

    name = "bench_example_pd"
    summary = "benchmark: PD towards the neighbours' average, Python floats"

    def __init__(self, k1: float = 8.0, k2: float = 2.0):
        self.k1, self.k2 = float(k1), float(k2)

    def setup(self, context):
        self.context = context
        half = context.n_states // 2  # [positions..., velocities...]
        self.position = int(np.flatnonzero(context.C[0, :half])[0])  # y = C x picks the cart position
        self.velocity = self.position + half
        self.weights = tuple(float(a) for a in context.in_weights)
        self.leader_weight = float(context.leader_gain)
        self.total = sum(self.weights) + self.leader_weight

    def step(self, inputs):
        x = inputs.measurement
        y, ydot = x.item(self.position), x.item(self.velocity)
        heard = 0.0
        for a, message in zip(self.weights, inputs.neighbour_messages):
            heard += a * message
        if inputs.leader_message is not None:
            heard += self.leader_weight * inputs.leader_message
        r = heard / self.total if self.total else y
        return Command(-self.k1 * (y - r) - self.k2 * ydot, y, r)


class ExamplePDLawNumpy(ExamplePDLaw):
    """:class:`ExamplePDLaw` written the first way that comes to mind: numpy on every step
    (the "before" of docs/performance.md; the same control law, ~25x its cost)."""

    name = "bench_example_pd_numpy"
    summary = "benchmark: PD towards the neighbours' average, numpy per step"

    def setup(self, context):
        self.context = context
        self.weights = np.array(context.in_weights + ((1.0,) if context.hears_leader else ()))

    def step(self, inputs):
        x = inputs.measurement
        half = x.shape[0] // 2
        C = self.context.C[0, :half]
        y, ydot = float(C @ x[:half]), float(C @ x[half:])
        heard = inputs.neighbour_messages + ((inputs.leader_message,) if inputs.leader_message is not None else ())
        received = np.array(heard, dtype=float)
        r = float(self.weights @ received / self.weights.sum()) if received.size else y
        u = -self.k1 * (y - r) - self.k2 * ydot
        return Command(float(u), y, r)


class ReplayLaw(Law):
    """Returns recorded voltages, one per tick (``voltages[agent index][tick]``, Python floats):
    another law's physics, through the same dispatcher, at a trivial law's cost."""

    name = "bench_replay"
    summary = "benchmark: replays recorded voltages"

    def __init__(self, voltages=()):
        self.voltages = voltages

    def setup(self, context):
        self.mine = [float(u) for u in self.voltages[context.index]]
        self.tick = 0

    def step(self, inputs):
        voltage = self.mine[self.tick]
        self.tick += 1
        return Command(voltage, 0.0)


def _python_dispatcher_run(scenario, plant, graph, schedule, law, steps: int, *, on_tick=None):
    """``steps`` physics steps under the Python dispatcher running ``law``: (data, dispatcher, clock)."""
    from mjbench.laws.build import make_laws
    from mjbench.sim.callbacks import control_callback
    from mjbench.sim.dispatcher import NetworkDispatcher

    dispatcher = NetworkDispatcher(scenario, plant, graph, make_laws(scenario, law), schedule)
    data = plant.make_data()
    dispatcher.start(data)
    dispatcher.on_tick = on_tick
    with control_callback(dispatcher), _Clock() as clock:
        mujoco.mj_step(plant.model, data, nstep=steps)
    return data, dispatcher, clock


def recorded_voltages(scenario, plant, graph, schedule, law, steps: int) -> list[list[float]]:
    """The voltages ``law`` commands at every tick of a ``steps``-step run, per agent (for :class:`ReplayLaw`)."""
    ticks = []
    _python_dispatcher_run(scenario, plant, graph, schedule, law, steps,
                           on_tick=lambda d: ticks.append(d.latest.commanded_voltages_v.tolist()))
    return [list(column) for column in zip(*ticks)]


def _difference(timed: dict, minuend: str, subtrahend: str) -> dict:
    """Per round ``minuend - subtrahend`` (us per step, wall and CPU); the median of the rounds."""
    wall = [a - b for a, b in zip(timed[minuend]["repeats_us"], timed[subtrahend]["repeats_us"])]
    cpu = [a - b for a, b in zip(timed[minuend]["repeats_cpu_us"], timed[subtrahend]["repeats_cpu_us"])]
    return {
        "us_per_step": statistics.median(wall),
        "cpu_us_per_step": statistics.median(cpu),
        "repeats_us": wall,
        "repeats_cpu_us": cpu,
        "measured_as": f"{minuend} - {subtrahend}",
    }


def bench_python_laws(scenario, steps: int, repeat: int) -> dict:
    """What a Python law costs under the Python dispatcher, us per physics step.

    ``python_dispatcher_overhead``: the :class:`TrivialLaw` run minus ``mj_step`` of the same
    physics (zero control: the two trajectories are the same bit for bit, tested), i.e. the
    dispatcher's own work for all agents: the callback, sensors, messages, inputs, calls,
    checks, clip. ``example_python_law``: the :class:`ExamplePDLaw` run minus a
    :class:`ReplayLaw` run of its own voltages (the same physics and dispatcher work), i.e. the
    law's own ``step`` calls for all agents; ``example_python_law_numpy``: the same for
    :class:`ExamplePDLawNumpy`. A user's law costs about raw + overhead + its own steps.
    Every difference is taken within a round (all runs interleaved) and the median of the
    rounds is reported; the runs themselves are kept too.
    """
    plant, graph, schedule = _prepare(scenario)
    model = plant.model

    def raw_mj_step():
        d = plant.make_data()
        with _Clock() as clock:
            mujoco.mj_step(model, d, nstep=steps)
        return clock

    def closed_loop(law):
        return lambda: _python_dispatcher_run(scenario, plant, graph, schedule, law, steps)[2]

    plan = {"raw_mj_step": (raw_mj_step, steps), "trivial_law": (closed_loop(TrivialLaw), steps)}
    from mjbench.laws.learned import LearnedPolicyLaw

    for key, law in (("example_law", ExamplePDLaw), ("example_law_numpy", ExamplePDLawNumpy),
                     ("learned_law", LearnedPolicyLaw)):
        replay = ReplayLaw(recorded_voltages(scenario, plant, graph, schedule, law, steps))
        plan[key] = (closed_loop(law), steps)
        plan[f"{key}_replay"] = (closed_loop(replay), steps)
    timed = _round_robin(plan, repeat)
    return {
        "agents": len(graph.names),
        "steps": steps,
        "repeat": repeat,
        "python_dispatcher_overhead": _difference(timed, "trivial_law", "raw_mj_step"),
        "example_python_law": _difference(timed, "example_law", "example_law_replay"),
        "example_python_law_numpy": _difference(timed, "example_law_numpy", "example_law_numpy_replay"),
        "learned_python_law": _difference(timed, "learned_law", "learned_law_replay"),
        "runs": timed,
    }


def bench_batch(scenario, nsim: int, nthread: int, steps: int, repeat: int) -> dict:
    """Per simulation-step cost of ``mujoco.batch``: raw (zero control) and with the controller."""
    from mujoco import batch as mjbatch

    from mjbench.batch import MonteCarlo, with_overrides

    dt = scenario.physics.timestep_s
    run = with_overrides(scenario, {"duration": steps * dt})
    mc = MonteCarlo([run] * nsim, nthread=nthread, check_period_s=max(dt, steps * dt / 5))
    model = mc.plants[0].model

    def raw():
        b = mjbatch.Batch(model, nsim=nsim, nthread=nthread)
        b.reset(keyframe=0)
        with _Clock() as clock:
            b.step(nstep=steps)
        return clock

    def controlled():
        result = mc.run(progress=False)
        bad = [r.status for r in result.runs if r.status != "completed"]
        if bad:
            raise RuntimeError(f"benchmark batch: {len(bad)} runs did not complete ({bad[0]})")
        clock = _Clock()
        clock.wall, clock.cpu = result.wall_time_s, result.cpu_time_s
        return clock

    timed = _round_robin({"raw": (raw, steps * nsim), "controlled": (controlled, steps * nsim)}, repeat)
    out = {"nsim": nsim, "nthread": nthread, "steps": steps, **timed}
    out["ratio"] = out["controlled"]["us_per_step"] / out["raw"]["us_per_step"]
    out["throughput_fraction"] = 1.0 / out["ratio"]
    out["cpu_ratio"] = out["controlled"]["cpu_us_per_step"] / out["raw"]["cpu_us_per_step"]
    return out


def bench_carts(base, carts: list[int], graph: str, steps: int, repeat: int, reference_steps: int) -> list[dict]:
    """Per-step cost against the number of carts (raw, replay, fast with and without logging, reference)."""
    from mjbench.scenario.generators import n_cart_scenario
    from mjbench.batch import with_overrides

    keys = ("raw_rollout", "replay_rollout", "fast_logging_off", "fast_logging_on", "reference_logging_on")
    rows = []
    for n in carts:
        scenario = with_overrides(n_cart_scenario(n, graph=graph, base=base), list(BENCH_OVERRIDES))
        r = bench_single(scenario, steps, repeat, reference_steps, dm_control=False)
        row = {"carts": n, "graph": graph}
        for key in keys:
            row[f"{key}_us"] = r[key]["us_per_step"]
            row[f"{key}_cpu_us"] = r[key]["cpu_us_per_step"]
        for key in ("fast_logging_on", "reference_logging_on"):
            row[f"{key}_cpu_ratio_to_raw"] = r[key]["cpu_ratio_to_raw"]
            row[f"{key}_cpu_ratio_to_replay"] = r[key]["cpu_ratio_to_replay"]
        rows.append(row)
    return rows


def bench_sims(scenario, sims: list[int], nthread: int, steps: int, repeat: int) -> list[dict]:
    """Per simulation-step cost against the number of simulations in one batch."""
    rows = []
    for nsim in sims:
        r = bench_batch(scenario, nsim, nthread, steps, repeat)
        rows.append({
            "nsim": nsim,
            "nthread": nthread,
            "raw_us_per_sim_step": r["raw"]["us_per_step"],
            "controlled_us_per_sim_step": r["controlled"]["us_per_step"],
            "raw_cpu_us_per_sim_step": r["raw"]["cpu_us_per_step"],
            "controlled_cpu_us_per_sim_step": r["controlled"]["cpu_us_per_step"],
            "ratio": r["ratio"],
            "cpu_ratio": r["cpu_ratio"],
            "controlled_sim_steps_per_s": 1e6 / r["controlled"]["us_per_step"],
        })
    return rows


def machine() -> dict:
    cpu = platform.processor() or ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {
        "cpu": cpu,
        "cpus": os.cpu_count(),
        "python": sys.version.split()[0],
        "mujoco": mujoco.__version__,
        "numpy": np.__version__,
        "platform": platform.platform(),
        "load_average": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
    }


def run_benchmarks(
    scenario_path: str = "scenarios/paper.yaml",
    *,
    overrides: tuple[str, ...] = (),
    steps: int = 3000,
    reference_steps: int = 1000,
    repeat: int = 15,
    nsim: int = 64,
    nthread: int | None = None,
    carts: tuple[int, ...] = (3, 6, 12, 24),
    sims: tuple[int, ...] = (1, 8, 64, 256),
    scaling_steps: int = 2000,
    graph: str = "chain",
    progress=print,
) -> dict:
    """Every measurement of the module docstring; returns the JSON-ready results."""
    from mjbench.scenario import load_scenario

    nthread = nthread or os.cpu_count() or 1
    import scipy.linalg  # noqa: F401  (loaded first, so that its OpenBLAS is limited too)

    blas = limit_blas_threads(1)
    all_overrides = list(BENCH_OVERRIDES) + list(overrides)
    scenario = load_scenario(scenario_path, all_overrides)
    report = {
        "machine": machine(),
        "scenario": str(scenario_path),
        "overrides": all_overrides,
        "steps": steps,
        "reference_steps": reference_steps,
        "repeat": repeat,
        "timestep_s": scenario.physics.timestep_s,
        "control_period_s": scenario.control.period_s,
        "blas_threads_limited_to_1": blas,
    }
    progress(f"single run: {steps} steps x {repeat} repeats ...")
    report["single"] = bench_single(scenario, steps, repeat, reference_steps)
    progress(f"Python laws: {reference_steps} steps x {repeat} repeats ...")
    report["python_law"] = bench_python_laws(scenario, reference_steps, repeat)
    progress(f"batch: {nsim} simulations on {nthread} threads ...")
    report["batch"] = bench_batch(scenario, nsim, nthread, max(500, steps // 3), repeat)
    if carts:
        progress(f"scaling with carts {list(carts)} ...")
        base = load_scenario(scenario_path, list(overrides))
        report["scaling_carts"] = bench_carts(base, list(carts), graph, scaling_steps, max(1, repeat // 2),
                                              max(100, reference_steps // 5))
    if sims:
        progress(f"scaling with simulations {list(sims)} ...")
        report["scaling_sims"] = bench_sims(scenario, list(sims), nthread, max(200, scaling_steps // 4),
                                            max(1, repeat // 2))
    return report


def format_report(report: dict) -> str:
    """The tables printed by ``mjbench bench`` (us per 1 ms physics step; minimum over the rounds)."""
    lines = []
    m = report["machine"]
    lines.append(f"{m['cpu']} ({m['cpus']} CPUs), MuJoCo {m['mujoco']}, Python {m['python']}, load {m.get('load_average')}")
    lines.append(f"scenario {report['scenario']} with {' '.join(report['overrides'])}")
    lines.append("")
    lines.append(f"{'single run':34s} {'wall us':>8s} {'x raw':>6s} {'x replay':>8s} {'cpu us':>8s} {'x raw':>6s} {'x replay':>8s}")
    for name, e in report["single"].items():
        if "us_per_step" not in e:
            lines.append(f"{name:34s} {e.get('error', '')}")
            continue
        lines.append(
            f"{name:34s} {e['us_per_step']:8.2f} {e['ratio_to_raw']:6.2f} {e['ratio_to_replay']:8.2f} "
            f"{e['cpu_us_per_step']:8.2f} {e['cpu_ratio_to_raw']:6.2f} {e['cpu_ratio_to_replay']:8.2f}"
        )
    p = report.get("python_law")
    if p:
        lines.append("")
        lines.append(f"{'Python law, ' + str(p['agents']) + ' agents (median of rounds)':50s} {'wall us':>8s} {'cpu us':>8s}   per step")
        for key, label in (("python_dispatcher_overhead", "python dispatcher overhead"),
                           ("example_python_law", "example Python law (PD, floats)"),
                           ("example_python_law_numpy", "example Python law (PD, numpy)"),
                           ("learned_python_law", "learned law (consensus + MLP, reference step)")):
            e = p[key]
            lines.append(f"{label:50s} {e['us_per_step']:8.2f} {e['cpu_us_per_step']:8.2f}   ({e['measured_as']})")
        lines.append("a Python law costs about: raw physics + the dispatcher overhead + its own step() calls")
    b = report.get("batch")
    if b:
        lines.append("")
        lines.append(
            f"mujoco.batch, {b['nsim']} sims, {b['nthread']} threads, per sim-step: raw {b['raw']['us_per_step']:.2f} us, "
            f"controlled {b['controlled']['us_per_step']:.2f} us (x{b['ratio']:.2f} wall, x{b['cpu_ratio']:.2f} cpu; "
            f"throughput {100 * b['throughput_fraction']:.0f} % of raw)"
        )
    rows = report.get("scaling_carts")
    if rows:
        lines.append("")
        lines.append("cpu us per step     raw   replay  fast off  fast on  x raw  x replay  reference  x raw")
        for r in rows:
            lines.append(
                f"{r['carts']:5d} carts   {r['raw_rollout_cpu_us']:8.2f} {r['replay_rollout_cpu_us']:8.2f} "
                f"{r['fast_logging_off_cpu_us']:9.2f} {r['fast_logging_on_cpu_us']:8.2f} "
                f"{r['fast_logging_on_cpu_ratio_to_raw']:6.2f} {r['fast_logging_on_cpu_ratio_to_replay']:9.2f} "
                f"{r['reference_logging_on_cpu_us']:10.1f} {r['reference_logging_on_cpu_ratio_to_raw']:6.1f}"
            )
    rows = report.get("scaling_sims")
    if rows:
        lines.append("")
        lines.append(f"{'batch':>10s} {'raw us':>8s} {'ctrl us':>8s} {'x wall':>7s} {'x cpu':>6s} {'sim-steps/s':>12s}   (wall us per sim-step)")
        for r in rows:
            lines.append(
                f"{r['nsim']:5d} sims {r['raw_us_per_sim_step']:8.2f} {r['controlled_us_per_sim_step']:8.2f} "
                f"{r['ratio']:7.2f} {r['cpu_ratio']:6.2f} {r['controlled_sim_steps_per_s']:12.0f}"
            )
    return "\n".join(lines)


def write_plot(report: dict, path: Path) -> None:
    """Two panels: CPU cost per step against carts, and per sim-step against simulations."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    rows = report.get("scaling_carts") or []
    if rows:
        n = [r["carts"] for r in rows]
        ax = axes[0]
        ax.plot(n, [r["raw_rollout_cpu_us"] for r in rows], "o-", label="physics only: rollout, zero control")
        ax.plot(n, [r["replay_rollout_cpu_us"] for r in rows], "o--", label="physics only: rollout, closed-loop voltages")
        ax.plot(n, [r["fast_logging_on_cpu_us"] for r in rows], "s-", label="closed loop, fast (C), logging on")
        ax.plot(n, [r["reference_logging_on_cpu_us"] for r in rows], "^-", label="closed loop, reference (Python)")
        ax.set_xscale("log", base=2)
        ax.set_yscale("log")
        ax.set_xticks(n, [str(v) for v in n])
        ax.set_xlabel("carts")
        ax.set_ylabel("CPU us per 1 ms step")
        ax.set_title(f"one simulation ({rows[0]['graph']} graph)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    rows = report.get("scaling_sims") or []
    if rows:
        n = [r["nsim"] for r in rows]
        ax = axes[1]
        ax.plot(n, [r["raw_us_per_sim_step"] for r in rows], "o-", label="mujoco.batch, zero control")
        ax.plot(n, [r["controlled_us_per_sim_step"] for r in rows], "s-", label="mujoco.batch + C controller, logging on")
        ax.set_xscale("log", base=2)
        ax.set_xticks(n, [str(v) for v in n])
        ax.set_xlabel("simulations in the batch")
        ax.set_ylabel("wall us per simulation-step")
        ax.set_title(f"Monte Carlo, 3 carts, {rows[0]['nthread']} threads")
        ax.set_ylim(bottom=0)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def command_bench(args: argparse.Namespace) -> int:
    """Run the benchmarks, print the tables, write the JSON (and the plot)."""
    from mjbench.io.atomic import write_text_atomic

    progress = lambda text: print(text, file=sys.stderr, flush=True)  # noqa: E731
    if args.python_law is not None or args.pipeline:
        from mjbench.pipeline_bench import bench_pipeline, bench_python_law, format_pipeline, format_python_law

        if args.python_law is not None:
            report = bench_python_law(args.python_law or None, duration_s=20.0 if args.quick else 60.0, jobs=args.jobs,
                                      rounds=1 if args.quick else min(args.repeat, 2), progress=progress)
        else:
            repeat = 1 if args.quick else min(args.repeat, 3)
            short, long = (20.0, 60.0) if args.quick else (20.0, 120.0)
            report = bench_pipeline(args.scenario, tuple(args.overrides), short_s=short, long_s=long, repeat=repeat,
                                    progress=progress)
        report["machine"] = machine()
        print(format_python_law(report) if args.python_law is not None else format_pipeline(report))
        out = Path(args.out)
        write_text_atomic(out, json.dumps(report, indent=2) + "\n")
        print(f"wrote {out}")
        return 0
    if args.quick:
        args.steps, args.reference_steps, args.repeat = min(args.steps, 2000), min(args.reference_steps, 300), min(args.repeat, 3)
        args.carts = args.carts if args.carts_given else (3, 6)
        args.sims = args.sims if args.sims_given else (8, 64)
        args.scaling_steps = min(args.scaling_steps, 1000)
    report = run_benchmarks(
        args.scenario,
        overrides=tuple(args.overrides),
        steps=args.steps,
        reference_steps=args.reference_steps,
        repeat=args.repeat,
        nsim=args.nsim,
        nthread=args.threads,
        carts=args.carts,
        sims=args.sims,
        scaling_steps=args.scaling_steps,
        graph=args.graph,
        progress=progress,
    )
    print(format_report(report))
    out = Path(args.out)
    write_text_atomic(out, json.dumps(report, indent=2) + "\n")
    print(f"wrote {out}")
    if args.plot:
        write_plot(report, Path(args.plot))
        print(f"wrote {args.plot}")
    return 0


def register_bench_command(subparsers) -> argparse.ArgumentParser:
    """Add ``mjbench bench`` to ``subparsers`` (the parser lives in :mod:`mjbench.bench_cli`),
    running :func:`command_bench` in this process."""
    from mjbench.bench_cli import register_bench_command as register

    parser = register(subparsers)
    parser.set_defaults(handler=command_bench)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Stand-alone entry point (``python -m mjbench.bench``), same options as ``mjbench bench``."""
    from mjbench.errors import MjbenchInputError

    parser = argparse.ArgumentParser(prog="mjbench")
    sub = parser.add_subparsers(dest="command", required=True)
    register_bench_command(sub)
    args = parser.parse_args(["bench", *(sys.argv[1:] if argv is None else argv)])
    try:
        return args.handler(args)
    except MjbenchInputError as error:
        print(f"mjbench bench: error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
