"""Lockstep: R runs of a vectorized Python law, its step called once per agent per tick for all of them.

A law with ``vectorized = True`` (:mod:`mjbench.laws.api`, docs/laws.md "Writing a fast law")
takes its inputs with a leading run axis. :class:`Lockstep` steps R runs of one such law
together, the way vectorized RL environments do, with everything around the law done by the
compiled kernel (``kernel.c``; each agent is of kind ``L_EXTERNAL``). Each control tick:

1. ``mjb_lockstep_sense`` (C, all runs): each run's quantized encoders, derivative filter and
   sensor faults, the messages of the previous tick through its link faults (delay, loss, cut,
   false reference), and the leader's y0, into arrays agent by agent: readings (R, n_k),
   in-neighbours' messages (R, n_in_k), y0 (R,) where agent k hears the leader;
2. each agent's ``law.step(inputs)`` once, for the R runs (Python);
3. ``mjb_lockstep_finish`` (C, all runs): the commands into each run's record, its actuator
   faults, the DAC clip, ``ctrl``, the leader's advance and the log row;
4. every run's ``control_substeps`` physics steps (``mujoco.mj_step`` per run, no control
   callback: the tick computed before ``mj_step`` is the one the callback computes inside it,
   after the position and velocity stages, which change neither qpos, qvel nor time).

One MjData per run stepped from Python costs no more than a ``mujoco.batch`` step here (per
run-step, 2 shared cores: 15 / 12 / 7 / 11 us for R = 4 / 8 / 16 / 32, against 15 / 14 / 7 / 10
us for a one-thread batch and 41 / 24 / 13 / 14 us for a two-thread one: a step of 1 ms of the
paper plant is too short to share between threads), and keeps each run's MjData at hand for the
phases and its monitor.

Every run has its own watch (:class:`~mjbench.stepping.watch.RunWatch`: the run monitor, a
non-finite command, the stop rule), checked after every ``safety.check_period_s`` as in the runner; a run that stops is dropped from
the stepping while the others go on. Its row of the law's inputs then keeps its last values
and its row of the outputs is ignored (the row rule makes the other rows independent of it).
Each result is what :func:`mjbench.sweep.executors.execute_run` gives the run alone (same
series, metrics, events and end: tests/test_lockstep.py), so a sweep's or a suite's records do
not depend on the path a run took.

The runs of a group must agree on duration, physics timestep, control, record and check
periods, compile to plants of equal sizes, run one law with one set of settings, and give each
agent the same :class:`~mjbench.laws.api.AgentContext` (the same nominal model, gains, graph,
period and limits; masses enter the nominal model): one law instance per agent serves them all.
The true plant's friction and cable, seeds, faults and initial angles may differ.

:class:`LockstepAbort` is raised where the group cannot go on together (MuJoCo raised in one
run, or a run's clock left the others'); the caller runs those runs alone instead.
"""

from __future__ import annotations

import ctypes
import dataclasses
import json
import math
import time

import mujoco
import numpy as np

from mjbench.batch.montecarlo import (BatchRunResult, _plant_key, check_equal_sizes, check_shared_clock,
                                      monitored_result)
from mjbench.errors import MjbenchInputError
from mjbench.fast.build import load_kernel
from mjbench.fast.dispatcher import KernelSafetyFilter, series_from_log
from mjbench.fast.laws import ExternalAgent
from mjbench.fast.layout import InstanceStruct, NetworkParams, log_columns
from mjbench.laws.api import AdaptationSchedule, Inputs, LawError, law_label
from mjbench.laws.vectorized import context_difference, is_vectorized

_vp = ctypes.c_void_p


class LockstepAbort(RuntimeError):
    """The group cannot be stepped on together (a run's MuJoCo error, a run out of step):
    run its runs alone."""


class Lockstep:
    """Prepare R runs of one vectorized law (plants, kernel parameters, laws); :meth:`run` steps them.

    Args:
        scenarios: the runs (see the module docstring for what they must share).
        law: the law (a name, a Law subclass or a configured instance), default every
            scenario's ``controller.law`` with its ``controller.law_settings``.
        check_design: refuse runs whose design checks fail (as ``run_scenario`` does).

    Raises:
        MjbenchInputError: a law that is not vectorized, or is centralized; runs that cannot
            share a group (naming the run and what differs); a failing design check.
    """

    def __init__(self, scenarios, *, law=None, check_design: bool = True):
        from mjbench.scenario.parts import resolve
        from mjbench.laws.build import agent_contexts, make_laws
        from mjbench.platform.builder import build_plant

        scenarios = tuple(scenarios)
        if not scenarios:
            raise MjbenchInputError("a lockstep group needs at least one scenario")
        check_shared_clock(scenarios, monitored=True)
        first = scenarios[0]
        if law is None:
            for k, s in enumerate(scenarios):
                if (s.controller.law, dict(s.controller.law_settings)) != (first.controller.law,
                                                                            dict(first.controller.law_settings)):
                    raise MjbenchInputError(
                        f"run {k} ({s.name}): controller.law {s.controller.law!r} with settings "
                        f"{dict(s.controller.law_settings)}, but run 0 has {first.controller.law!r} with "
                        f"{dict(first.controller.law_settings)}; a lockstep group runs one law with one set of settings")
        if check_design:
            from mjbench.runner import check_design as _check

            seen = set()
            for s in scenarios:
                doc = s.model_dump(mode="json")
                key = json.dumps({k: doc[k] for k in ("platform", "physics", "controller", "graph", "design")},
                                 sort_keys=True)
                if key not in seen:
                    seen.add(key)
                    _check(s)
        laws = make_laws(first, law)
        prototype = next(iter(laws.values()))
        self.law_name = law_label(prototype)
        if not is_vectorized(prototype):
            raise MjbenchInputError(
                f"law {self.law_name!r} is not vectorized (its class does not set vectorized = True): lockstep "
                "steps vectorized laws only (docs/laws.md, 'Writing a fast law'); run it with run_scenario or a sweep")
        if getattr(type(prototype), "information", "local") != "local":
            raise MjbenchInputError(f"law {self.law_name!r} is centralized (information = 'global'); lockstep steps "
                                    "distributed laws only: run it with run_scenario")
        self.scenarios = scenarios
        self.law_settings = prototype.settings()
        contexts = agent_contexts(first)  # what make_laws set the laws up with
        for k, s in enumerate(scenarios[1:], start=1):
            for name, context in agent_contexts(s).items():
                why = context_difference(contexts.get(name), context)
                if why:
                    raise MjbenchInputError(
                        f"run {k} ({s.name}): agent {name!r}'s context differs from run 0's ({why}); one law "
                        "instance per agent serves a lockstep group: group runs with the same nominal design")
        self.lib = load_kernel()
        plants: dict[str, object] = {}
        self.plants = []
        resolved_runs = [resolve(s) for s in scenarios]  # each run's plain parts, once
        for s, resolved in zip(scenarios, resolved_runs):
            key = _plant_key(s)
            if key not in plants:
                plants[key] = build_plant(resolved.plant)
            self.plants.append(plants[key])
        check_equal_sizes(self.plants)
        self.names = tuple(laws)
        self.laws = [laws[name] for name in self.names]
        self.contexts = [contexts[name] for name in self.names]
        externals = [ExternalAgent(c, float(law.initial_message())) for c, law in zip(self.contexts, self.laws)]
        self.params: list[NetworkParams] = []
        for s, plant, resolved in zip(scenarios, self.plants, resolved_runs):
            graph = resolved.graph
            if tuple(graph.names) != self.names:
                raise MjbenchInputError(f"scenario {s.name!r}: its agents {tuple(graph.names)} are not run 0's {self.names}")
            schedule = AdaptationSchedule(s.adaptation.mode, s.adaptation.switch_time_s)
            self.params.append(NetworkParams(s, plant, graph, externals, schedule, self.lib.mjb_maxq()))
        self._externals = externals
        self.nsim = len(scenarios)
        self.period_s = first.control.period_s
        self.substeps = first.control_substeps
        self.n_steps = int(round(first.duration / first.physics.timestep_s))
        self.record_every = first.record_every
        self.log_rows = self.n_steps // self.substeps // self.record_every + 1
        self.check_every = max(1, int(round(first.safety.check_period_s / first.physics.timestep_s)))

    # --- the stepping ------------------------------------------------------------------------

    def run(self) -> tuple[BatchRunResult, ...]:
        """Step every run to its end or its stop; each result as the runner ends it (see the
        module docstring). Raises :class:`LockstepAbort` if the runs cannot go on together, a
        LawError if the law raises or returns the wrong shapes."""
        from mjbench.stepping.watch import RunWatch

        R, N, lib = self.nsim, len(self.names), self.lib
        datas = [plant.make_data() for plant in self.plants]
        width = max(p.layout.size for p in self.params)
        states = np.zeros((R, width))
        magic = lib.mjb_magic()
        for r, (p, data) in enumerate(zip(self.params, datas)):
            states[r, : p.layout.size] = p.initial_state(self._externals, data, magic, r)
        columns = log_columns(N)
        logs = np.full((R, self.log_rows, columns), np.nan)
        instances = (InstanceStruct * R)()
        for r, p in enumerate(self.params):
            instances[r].net = p.address
            instances[r].log = logs[r].ctypes.data
            instances[r].log_rows, instances[r].log_every, instances[r].log_cols = self.log_rows, self.record_every, columns
        models = (_vp * R)(*[plant.model._address for plant in self.plants])
        data_ptrs = (_vp * R)(*[d._address for d in datas])
        alive = np.ones(R, dtype=np.uint8)
        sizes = [c.n_states for c in self.contexts]
        fan_in = [len(c.in_neighbours) for c in self.contexts]
        meas = np.zeros(max(1, R * sum(sizes)))
        recv = np.zeros(max(1, R * sum(fan_in)))
        leader = np.zeros((N, R))
        commands = np.zeros((3, N, R))  # voltages, messages, references
        volt, msg, ref = commands
        shared = (R, ctypes.addressof(instances), states.ctypes.data, width, ctypes.addressof(models),
                  ctypes.addressof(data_ptrs), alive.ctypes.data)
        sense_args = shared + (meas.ctypes.data, recv.ctypes.data, leader.ctypes.data)
        finish_args = shared + (volt.ctypes.data, msg.ctypes.data, ref.ctypes.data)
        plan = []
        m0 = r0 = 0
        for k, (law, n, nin, c) in enumerate(zip(self.laws, sizes, fan_in, self.contexts)):
            plan.append((k, law, self.names[k], m0, m0 + R * n, n, r0, r0 + R * nin, nin, bool(c.hears_leader)))
            m0, r0 = m0 + R * n, r0 + R * nin
        adaptive = tuple(law for law in self.laws if hasattr(law, "adaptation_on"))
        fields = _FieldRecorder(self.laws, self.names, R, self.log_rows)
        watches = [RunWatch(s, plant, self.names, kernel=lib, law_name=self.law_name)
                   for plant, s in zip(self.plants, self.scenarios)]
        steps = np.zeros(R, dtype=int)
        running = list(range(R))
        filters = [None if p.filter_layout is None else KernelSafetyFilter(p, lambda r=r: states[r])
                   for r, p in enumerate(self.params)]
        pairs = [(plant.model, d) for plant, d in zip(self.plants, datas)]
        sense, finish, step = lib.mjb_lockstep_sense, lib.mjb_lockstep_finish, mujoco.mj_step
        substeps, check_every, n_steps = self.substeps, self.check_every, self.n_steps
        new_inputs = tuple.__new__
        start = time.perf_counter()
        done = 0
        while done < n_steps and running:
            if done % substeps == 0:  # a control tick: sense, the laws, finish
                tick = done // substeps
                t = tick * self.period_s
                got = sense(*sense_args)
                if got != tick:
                    raise LockstepAbort(f"a run's clock is not at tick {tick} (got {got}); run these runs alone")
                readings, heard, y0 = meas.copy(), recv.copy(), leader.copy()
                readings.flags.writeable = heard.flags.writeable = y0.flags.writeable = False
                for k, law, name, a, b, n, c, e, nin, hears in plan:
                    inputs = new_inputs(Inputs, (t, readings[a:b].reshape(R, n), heard[c:e].reshape(R, nin),
                                                 y0[k] if hears else None, None))
                    try:
                        command = law.step(inputs)
                        volt[k] = command[0]
                        msg[k] = command[1]
                        reference = command[2] if len(command) > 2 else None
                        ref[k] = math.nan if reference is None else reference
                    except LawError:
                        raise
                    except Exception as error:  # noqa: BLE001 - a law's bug (or wrong shapes), reported by name
                        raise LawError(f"law {self.law_name!r}, agent {name!r}, t = {t:.3f} s: step() for {R} runs "
                                       f"in lockstep raised {type(error).__name__}: {error}") from error
                any_on = any(law.adaptation_on(t) for law in adaptive) if adaptive else False
                finish(*finish_args, int(any_on))
                if tick % self.record_every == 0:
                    fields.record(tick // self.record_every)
            chunk = min(substeps - done % substeps, check_every - done % check_every, n_steps - done)
            for r in running:
                try:
                    step(*pairs[r], chunk)
                except Exception as error:  # noqa: BLE001 - MuJoCo raised: the run alone reports it
                    raise LockstepAbort(f"run {r} ({self.scenarios[r].name}): MuJoCo raised {error}") from error
                steps[r] += chunk
            done += chunk
            if done % check_every == 0:
                for r in tuple(running):
                    if filters[r] is not None:
                        filters[r].drain()  # the filter's ring, every watch period
                    data = datas[r]
                    watches[r].check(round(float(data.time), 9), data, _LatestTick(self.names, states[r], self.params[r].layout))
                    if watches[r].stop_reason:
                        alive[r] = 0
                        running.remove(r)
        self.wall_time_s = time.perf_counter() - start
        results = []
        for r, (s, p) in enumerate(zip(self.scenarios, self.params)):
            tick = int(states[r, p.layout.tick])
            count = 0 if tick < 0 else min(self.log_rows, tick // self.record_every + 1)
            series = series_from_log(logs[r, :count], self.names, self.law_name)
            series = dataclasses.replace(series, fields=fields.of_run(r, count), field_units=dict(fields.units))
            results.append(monitored_result(s, p, series, watches[r], tick, float(datas[r].time), int(steps[r]),
                                            safety_filter=filters[r]))
        return tuple(results)


class _LatestTick:
    """What :func:`mjbench.stepping.watch.nonfinite_commands` reads of a dispatcher, from a run's state
    (the voltages the law asked for at the latest tick of one run)."""

    def __init__(self, names, state: np.ndarray, layout):
        self.names = names
        self._state, self._layout = state, layout

    def commanded_voltages(self) -> np.ndarray:
        return self._state[self._layout.ucmd : self._layout.ucmd + len(self.names)]

    @property
    def latest(self):
        from types import SimpleNamespace

        return SimpleNamespace(time_s=float(self._state[self._layout.rec_time]))


class _FieldRecorder:
    """The laws' declared fields at every record instant, for all runs: per agent and field an
    (R, rows) or (R, rows, width) array (NaN where the law gave no value)."""

    def __init__(self, laws, names, runs: int, rows: int):
        from mjbench.sim.recorder import field_widths

        self.plan = []
        self.arrays: dict[str, np.ndarray] = {}
        self.units: dict[str, str] = {}
        for law, name, widths in zip(laws, names, field_widths(laws, len(names))):
            keys = []
            for f in type(law).fields:
                key = f"{name}/{f.name}"
                width = widths[f.name]
                self.arrays[key] = np.full((runs, rows) if width == 1 else (runs, rows, width), np.nan)
                self.units[key] = f.unit
                keys.append((f.name, key))
            if keys:
                self.plan.append((law, name, keys))

    def record(self, row: int) -> None:
        for law, name, keys in self.plan:
            logged = law.log()
            for field_name, key in keys:
                value = logged.get(field_name)
                if value is not None:
                    try:
                        self.arrays[key][:, row] = value
                    except (TypeError, ValueError) as error:
                        raise LawError(f"law {law_label(law)!r}, agent {name!r}: log() field {field_name!r} of shape "
                                       f"{np.shape(value)} does not fit (R, ...) = {self.arrays[key][:, row].shape} "
                                       f"({error})") from None

    def of_run(self, r: int, count: int) -> dict:
        return {key: values[r, :count].copy() for key, values in self.arrays.items()}


def run_lockstep(scenarios, *, law=None, **options) -> tuple[BatchRunResult, ...]:
    """Run the scenarios of one vectorized law together (see :class:`Lockstep`)."""
    return Lockstep(scenarios, law=law, **options).run()


__all__ = ["Lockstep", "LockstepAbort", "run_lockstep"]
