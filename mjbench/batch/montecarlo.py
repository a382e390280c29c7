"""Monte Carlo: many runs of one scenario, stepped together with ``mujoco.batch``.

Each run is a full :class:`~mjbench.scenario.schema.Scenario` (friction, cable, masses,
gains, graph, seeds may all differ; see :mod:`mjbench.batch.variations`). The runs are the
rows of one ``mujoco.batch.Batch``; the controller is the compiled kernel of
:mod:`mjbench.fast` installed as a C ``mjcb_control``, which ``mujoco.batch`` calls inside
every simulation's ``mj_step`` on its worker threads, without the GIL:

* the controller state of run k lives in its ``userdata`` (the batch's state rows carry
  it: mjSTATE_USERDATA is part of mjSTATE_INTEGRATION); ``userdata[1]`` = k names run k's
  parameters in the kernel's registry;
* the recorder's signals are written by the kernel into run k's own log rows, so nothing
  runs in Python between the batch's steps but a divergence check every ``check_period_s``.

Plants that differ (friction, cable, masses, initial angles) are compiled per run and set
with ``Batch.set_models``; they must have the same sizes (same carts and pendulums, and the
same effects switched on). Runs sharing a plant share its model.

A batched run gives the same trajectory as ``run_scenario`` of its scenario (bit for bit:
the batch is bit-identical to stepping one MjData per run, and the kernel matches the
reference controller; tests/test_batch_montecarlo.py).
"""

from __future__ import annotations

import ctypes
import json
import os
import time
from dataclasses import dataclass
from types import SimpleNamespace

import mujoco
import numpy as np
from mujoco import batch as mjbatch

from mjbench.control.network_setup import make_agents
from mjbench.scenario.parts import resolve
from mjbench.errors import MjbenchInputError
from mjbench.fast.build import function_address, load_kernel
from mjbench.fast.dispatcher import KernelSafetyFilter, plant_with_userdata, series_from_log
from mjbench.fast.layout import InstanceStruct, NetworkParams, log_columns
from mjbench.platform.builder import build_plant
from mjbench.scenario.schema import Scenario
from mjbench.sim.callbacks import control_callback
from mjbench.sim.dispatcher import AdaptationSchedule
from mjbench.sim.metrics import TimeSeries, compute_metrics

_BatchCallback = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_void_p)


@dataclass(frozen=True)
class BatchRunResult:
    """One run of a Monte Carlo batch.

    Attributes:
        scenario: the run's scenario.
        series: its recorded signals (as :class:`~mjbench.sim.recorder.Recorder` records them).
        metrics: :func:`~mjbench.sim.metrics.compute_metrics` over the analysis window.
        status: ``completed``, ``diverged`` (non-finite state or MuJoCo's bad-acceleration
            reset) or ``failed`` (MuJoCo raised; ``reason`` says what).
        time_s: simulation time reached.
    """

    scenario: Scenario
    series: TimeSeries
    metrics: dict
    status: str
    time_s: float
    reason: str = ""
    events: tuple = ()
    steps: int = 0


@dataclass(frozen=True)
class BatchResult:
    """All runs, plus how long the stepping took."""

    runs: tuple[BatchRunResult, ...]
    wall_time_s: float
    steps: int
    nthread: int
    cpu_time_s: float = 0.0

    @property
    def sim_steps_per_s(self) -> float:
        return len(self.runs) * self.steps / self.wall_time_s if self.wall_time_s > 0 else float("inf")


def check_shared_clock(scenarios, *, monitored: bool = False) -> None:
    """Refuse runs that cannot be stepped together: they must agree on duration, physics
    timestep, control and record periods (and, ``monitored``, the monitor's check period).

    Raises:
        MjbenchInputError: naming the first run and the key that differs from run 0's.
    """
    first = scenarios[0]
    keys = [("duration", lambda s: s.duration), ("physics.timestep_s", lambda s: s.physics.timestep_s),
            ("control.period_s", lambda s: s.control.period_s),
            ("outputs.record_period_s", lambda s: s.outputs.record_period_s)]
    if monitored:
        keys.append(("safety.check_period_s", lambda s: s.safety.check_period_s))
    for k, s in enumerate(scenarios):
        for what, value in keys:
            if value(s) != value(first):
                raise MjbenchInputError(f"run {k} ({s.name}): {what} = {value(s)}, but run 0 has {value(first)}; "
                                        "a batch steps them together")


def check_equal_sizes(plants) -> None:
    """Refuse compiled plants of different sizes (a batch steps equal sizes only)."""
    sizes = {(p.model.nq, p.model.nv, p.model.nu, p.model.na, p.model.nbody, p.model.ngeom) for p in plants}
    if len(sizes) > 1:
        raise MjbenchInputError(
            "the runs compile to plants of different sizes (carts, pendulums, or friction/cable switched "
            "on in some runs and off in others); a batch needs equal sizes: split the runs"
        )


def _plant_key(scenario: Scenario) -> str:
    """What the compiled plant depends on (runs with equal keys share one model)."""
    doc = scenario.model_dump(mode="json")
    return json.dumps({k: doc[k] for k in ("physics", "platform", "uncertainty")}, sort_keys=True)


class MonteCarlo:
    """Prepare a batch of runs (plants, controllers, logs); :meth:`run` steps them.

    Args:
        scenarios: the runs; they must agree on duration, physics timestep, control period
            and record period, and compile to plants of equal sizes.
        nthread: batch threads including the caller's (default: all CPUs).
        check_period_s: simulation time between divergence checks (and Ctrl-C points).
        check_design: refuse runs whose design checks fail (as run_scenario does).

    Raises:
        MjbenchInputError: runs that cannot share a batch, a failing design check.
    """

    def __init__(
        self,
        scenarios,
        *,
        nthread: int | None = None,
        check_period_s: float = 1.0,
        check_design: bool = True,
    ):
        scenarios = tuple(scenarios)
        if not scenarios:
            raise MjbenchInputError("a Monte Carlo batch needs at least one scenario")
        first = scenarios[0]
        check_shared_clock(scenarios)
        if check_design:
            from mjbench.runner import check_design as _check

            seen = set()
            for s in scenarios:
                doc = s.model_dump(mode="json")
                key = json.dumps({k: doc[k] for k in ("platform", "physics", "controller", "graph", "design")}, sort_keys=True)
                if key not in seen:
                    seen.add(key)
                    _check(s)
        self.scenarios = scenarios
        self.lib = load_kernel()
        self.magic = self.lib.mjb_magic()
        # plants (shared where equal), controllers, state sizes
        plants: dict[str, object] = {}
        run_plants = []
        resolved_runs = [resolve(s) for s in scenarios]  # each run's plain parts, once
        for s, resolved in zip(scenarios, resolved_runs):
            key = _plant_key(s)
            if key not in plants:
                plants[key] = build_plant(resolved.plant)
            run_plants.append(plants[key])
        self.params: list[NetworkParams] = []
        self.agents = []
        for s, plant, resolved in zip(scenarios, run_plants, resolved_runs):
            if s.controller.law != "thesis" or s.controller.law_settings:
                raise MjbenchInputError(
                    f"scenario {s.name!r}: mujoco.batch Monte Carlo runs the thesis law only (controller.law: "
                    f"{s.controller.law}); run other laws with run_scenario, compare or a sweep"
                )
            if s.safety.filter.draws_range_noise:
                raise MjbenchInputError(
                    f"scenario {s.name!r}: the compiled safety filter has no range-sensor noise "
                    "(safety.filter.range_sensor.noise_std_m > 0); run it with run_scenario or a sweep "
                    "(the reference dispatcher), or set noise_std_m: 0"
                )
            graph = resolved.graph
            agents = make_agents(resolved.plant, resolved.gains)
            ordered = [agents[name] for name in graph.names]
            schedule = AdaptationSchedule(s.adaptation.mode, s.adaptation.switch_time_s)
            self.params.append(NetworkParams(s, plant, graph, ordered, schedule, self.lib.mjb_maxq()))
            self.agents.append(ordered)
        self.state_size = max(p.layout.size for p in self.params)
        compiled = {}
        for key, plant in plants.items():
            compiled[key] = plant_with_userdata(plant, self.state_size)
        self.plants = [compiled[_plant_key(s)] for s in scenarios]
        check_equal_sizes(self.plants)
        self.nsim = len(scenarios)
        self.nthread = int(nthread) if nthread else (os.cpu_count() or 1)
        self.n_steps = int(round(first.duration / first.physics.timestep_s))
        n_ticks = self.n_steps // first.control_substeps
        self.record_every = first.record_every
        self.log_rows = n_ticks // self.record_every + 1
        self.names = [p.names for p in self.params]
        columns = max(log_columns(len(n)) for n in self.names)
        self.logs = np.full((self.nsim, self.log_rows, columns), np.nan)
        self._instances = (InstanceStruct * self.nsim)()
        for k, p in enumerate(self.params):
            inst = self._instances[k]
            inst.net = p.address
            inst.log = self.logs[k].ctypes.data
            inst.log_rows = self.log_rows
            inst.log_every = self.record_every
            inst.log_cols = columns
        self.check_steps = max(1, int(round(check_period_s / first.physics.timestep_s)))
        self._callback = _BatchCallback(function_address(self.lib, "mjb_control_batch"))

    def make_batch(self, *, persistent: bool = False) -> mjbatch.Batch:
        """A fresh Batch at every run's initial state, controller states in userdata
        (``persistent``: one MjData per run, so a run's contacts can be read after a step)."""
        models = [p.model for p in self.plants]
        b = mjbatch.Batch(models[0], nsim=self.nsim, nthread=self.nthread, persistent=persistent)
        if any(m is not models[0] for m in models):
            b.set_models(models)
        b.reset(keyframe=0)
        qpos = b.bind("qpos")
        userdata = b.bind("userdata")
        for k, (p, agents) in enumerate(zip(self.params, self.agents)):
            state = p.initial_state(agents, SimpleNamespace(qpos=qpos[k]), self.magic, k)
            userdata[k, : state.size] = state
        return b

    def run(self, *, progress: bool | None = None) -> BatchResult:
        """Step every run to the end; return their results."""
        b = self.make_batch()
        self.logs[...] = np.nan
        qpos, qvel = b.bind("qpos"), b.bind("qvel")
        status = ["completed"] * self.nsim
        reasons = [""] * self.nsim
        alive = np.ones(self.nsim, dtype=bool)
        bad_qacc = int(mujoco.mjtWarning.mjWARN_BADQACC)
        bar = None
        if progress or (progress is None and _isatty()):
            from tqdm import tqdm

            bar = tqdm(total=self.n_steps, desc=f"{self.nsim} runs", unit="step", unit_scale=True, leave=False)
        self.lib.mjb_set_batch(ctypes.addressof(self._instances), self.nsim)
        filters = self._filters(b)
        done = 0
        start, start_cpu = time.perf_counter(), time.process_time()
        try:
            with control_callback(self._callback):
                while done < self.n_steps and alive.any():
                    chunk = min(self.check_steps, self.n_steps - done)
                    ids = None if alive.all() else np.nonzero(alive)[0]
                    try:
                        b.step(ids, nstep=chunk)
                    except mjbatch.SimulationError as error:
                        for sim in error.ids:
                            alive[sim] = False
                            status[sim] = "failed"
                            reasons[sim] = b.error(int(sim))
                    done += chunk
                    for run_filter in filters:  # the filters' rings, drained every chunk
                        if run_filter is not None:
                            run_filter.drain()
                    finite = np.isfinite(qpos).all(axis=1) & np.isfinite(qvel).all(axis=1)
                    reset = b.warning[:, bad_qacc, 1] > 0
                    for sim in np.nonzero(alive & (~finite | reset))[0]:
                        alive[sim] = False
                        status[sim] = "diverged"
                        reasons[sim] = "non-finite state" if not finite[sim] else "MuJoCo reset a bad acceleration"
                    if bar is not None:
                        bar.update(chunk)
        finally:
            self.lib.mjb_set_batch(None, 0)
            if bar is not None:
                bar.close()
        wall, cpu = time.perf_counter() - start, time.process_time() - start_cpu
        userdata = b.bind("userdata")
        time_s = b.bind("time")
        runs = []
        for k, s in enumerate(self.scenarios):
            _, series = self._logged(k, userdata)
            count = series.time_s.size
            t0, t1 = s.analysis_window_s
            t1 = min(t1, float(series.time_s[-1]) if count else 0.0)
            metrics = compute_metrics(series, (t0, t1) if t1 > t0 else (0.0, t1)) if count else {}
            if filters[k] is not None:
                metrics["safety_filter"] = filters[k].report()
            runs.append(BatchRunResult(s, series, metrics, status[k], float(time_s[k]), reasons[k]))
        return BatchResult(tuple(runs), wall, self.n_steps, self.nthread, cpu)

    def _filters(self, b) -> list:
        """Per run, a reader of its safety filter in its state row (None for a run without one)."""
        userdata = b.bind("userdata")
        return [None if p.filter_layout is None else KernelSafetyFilter(p, lambda k=k: userdata[k])
                for k, p in enumerate(self.params)]

    def _logged(self, k: int, userdata) -> tuple[int, TimeSeries]:
        """Run k's last control tick and its log rows so far as a TimeSeries."""
        tick = int(userdata[k, self.params[k].layout.tick])
        count = 0 if tick < 0 else min(self.log_rows, tick // self.record_every + 1)
        names = self.names[k]
        return tick, series_from_log(self.logs[k, :count, : log_columns(len(names))], names)

    def run_monitored(self) -> tuple[BatchRunResult, ...]:
        """Step every run as :func:`~mjbench.runner.run_scenario` would, monitor included.

        Each run has its own :class:`~mjbench.adverse.monitors.RunMonitor`, checked after
        every ``safety.check_period_s`` of simulation (not after a last partial chunk, as in
        the runner); a run whose events call for a stop (``safety.on_failure``, or a
        non-finite state) stops there while the others go on. A numpy pass over all runs
        finds the ones whose monitor could see something new (a non-finite state, an angle
        past its limit, a saturated voltage, a rising warning counter, a contact, or a
        monitor still tracking one); only those are checked one by one, which gives exactly
        the runner's events. Each result's ``metrics`` is the runner's metrics object
        (``events`` and ``ended`` included; :func:`~mjbench.runner.summarize_run`).
        A run in which MuJoCo raised ends ``failed`` with MuJoCo's message.
        """
        from mjbench.stepping.watch import RunWatch

        first = self.scenarios[0]
        check_shared_clock(self.scenarios, monitored=True)
        check_every = max(1, int(round(first.safety.check_period_s / first.physics.timestep_s)))
        watches = [RunWatch(s, plant, names) for plant, names, s in zip(self.plants, self.names, self.scenarios)]
        monitors = [watch.monitor for watch in watches]
        if len({(tuple(m.hinge_qpos), tuple(m.actuators)) for m in monitors}) != 1:
            raise MjbenchInputError("the runs place their pendulums or motors differently; a monitored batch needs one layout")
        hinges, actuators = monitors[0].hinge_qpos, monitors[0].actuators
        limits = np.array([[s.safety.pendulum_limit_rad] for s in self.scenarios])
        thresholds = np.array([[s.platform.motor.voltage_limit_v * (1 - 1e-9)] for s in self.scenarios])
        b = self.make_batch(persistent=True)
        self.logs[...] = np.nan
        qpos, qvel, act, ctrl = b.bind("qpos"), b.bind("qvel"), b.bind("act"), b.bind("ctrl")
        ncon, sim_time = b.bind("ncon"), b.bind("time")
        seen = np.zeros(b.warning.shape[:2], dtype=int)  # each monitor's warnings_seen
        tracking = np.zeros(self.nsim, dtype=bool)  # a monitor in the middle of an episode
        failed = [""] * self.nsim
        steps = np.zeros(self.nsim, dtype=int)
        alive = np.ones(self.nsim, dtype=bool)
        self.lib.mjb_set_batch(ctypes.addressof(self._instances), self.nsim)
        filters = self._filters(b)
        done = 0
        try:
            with control_callback(self._callback):
                while done < self.n_steps and alive.any():
                    chunk = min(check_every, self.n_steps - done)
                    ids = None if alive.all() else np.nonzero(alive)[0]
                    stepping = alive.copy()
                    try:
                        b.step(ids, nstep=chunk)
                    except mjbatch.SimulationError as error:
                        for sim in error.ids:
                            alive[sim], stepping[sim] = False, False
                            failed[sim] = b.error(int(sim))
                    done += chunk
                    steps[stepping] += chunk
                    if chunk != check_every:
                        continue
                    for sim in np.nonzero(stepping)[0]:  # the filters' rings, drained every watch period
                        if filters[sim] is not None:
                            filters[sim].drain()
                    # one pass over all runs; per run only where its monitor could see something new
                    rising = b.warning[:, :, 1] > seen
                    angles = np.abs(qpos[:, hinges]) > limits
                    saturated = np.abs(ctrl[:, actuators]) >= thresholds
                    finite = bool(np.isfinite(qpos).all() and np.isfinite(qvel).all() and np.isfinite(act).all())
                    if (finite and not ncon.any() and not tracking.any() and not angles.any()
                            and not saturated.any() and not rising.any()):
                        continue
                    look = tracking | (ncon > 0) | angles.any(axis=1) | saturated.any(axis=1) | rising.any(axis=1)
                    if not finite:
                        look |= ~(np.isfinite(qpos).all(axis=1) & np.isfinite(qvel).all(axis=1) & np.isfinite(act).all(axis=1))
                    for sim in np.nonzero(look & stepping)[0]:
                        monitor = monitors[sim]
                        watches[sim].check(round(float(sim_time[sim]), 9), _SimView(b, int(sim), qpos, qvel, act, ctrl, ncon))
                        if monitor.warnings_seen is not None:
                            seen[sim] = monitor.warnings_seen
                        tracking[sim] = bool(monitor.past_limit or monitor.contacts or monitor.saturated_since)
                        if watches[sim].stop_reason:
                            alive[sim] = False
                            tracking[sim] = False
        finally:
            self.lib.mjb_set_batch(None, 0)
        userdata = b.bind("userdata")
        results = []
        for k, (s, p) in enumerate(zip(self.scenarios, self.params)):
            tick, series = self._logged(k, userdata)
            results.append(monitored_result(s, p, series, watches[k], tick, float(sim_time[k]), int(steps[k]),
                                            failed=failed[k], safety_filter=filters[k]))
        return tuple(results)


def monitored_result(scenario: Scenario, params: NetworkParams, series: TimeSeries, watch, tick: int,
                     reached_s: float, steps: int, *, failed: str = "", safety_filter=None) -> BatchRunResult:
    """One run's result as the runner ends it: its status (``failed`` with MuJoCo's message
    ``failed``, else the ``watch``'s: ``stopped`` by the stop rule or ``completed``), the watch's
    events and the fault events up to its last ``tick`` (as the runner adds them), and the
    runner's metrics object (:meth:`mjbench.stepping.watch.RunWatch.summary`); with the run's
    ``safety_filter`` (a :class:`~mjbench.fast.dispatcher.KernelSafetyFilter` on its state row),
    its ``safety_filter_active`` events and metrics.json's ``safety_filter``, as the runner."""
    from mjbench.adverse.monitors import Event
    from mjbench.stepping.status import RunStatus

    status = RunStatus("failed", reached_s, f"MuJoCo: {failed}") if failed else watch.status(reached_s)
    fault_events = [Event(e.time_s, e.kind, e.target, e.fault) for t, e in params.fault_tables.events if t <= tick]
    filter_events = list(safety_filter.events) if safety_filter is not None else []
    metrics, ordered = watch.summary(series, status, reached_s, fault_events + filter_events)
    if safety_filter is not None:
        metrics["safety_filter"] = safety_filter.report()
    return BatchRunResult(scenario, series, metrics, status.state, reached_s, status.reason, ordered, steps)


class _SimView:
    """What :class:`~mjbench.adverse.monitors.RunMonitor` reads of one run of a persistent
    batch: its state rows, counts and warnings; contacts from the run's own MjData."""

    def __init__(self, b: mjbatch.Batch, sim: int, qpos, qvel, act, ctrl, ncon):
        self._b, self._sim = b, sim
        self.qpos, self.qvel, self.act, self.ctrl = qpos[sim], qvel[sim], act[sim], ctrl[sim]
        self.ncon = int(ncon[sim])
        self.warning = SimpleNamespace(number=b.warning[sim, :, 1].astype(int))

    @property
    def contact(self):
        return self._b.get_data(self._sim).contact


def run_batch(scenarios, *, nthread: int | None = None, progress: bool | None = None, **options) -> BatchResult:
    """Run the scenarios together in one ``mujoco.batch`` (see :class:`MonteCarlo`)."""
    return MonteCarlo(scenarios, nthread=nthread, **options).run(progress=progress)


def _isatty() -> bool:
    import sys

    return sys.stderr.isatty()
