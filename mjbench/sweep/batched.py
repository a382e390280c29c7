"""The local executor's batched path: runs that can share a ``mujoco.batch`` step together.

A sweep's runs differ only in scenario values, so most can be stepped as the rows of one
batch (:meth:`mjbench.batch.MonteCarlo.run_monitored`: the compiled controller inside the
batch threads, each run with its own run monitor). Each batched run gives exactly the
outcome :func:`mjbench.sweep.executors.execute_run` gives it in a worker process (same
series, events, end and metrics; tests/test_sweep_batched.py), so a sweep's records do not
depend on the path a run took. Not batched (they run in worker processes):

* runs that ask for ``controller.implementation: reference``, or all when the compiled
  controller is unavailable;
* runs refused by their design checks (recorded ``failed`` by the worker, as always);
* runs with nobody to share a batch: runs share one when they agree on duration, physics
  timestep, control, record and check periods, and compile to plants of equal sizes.

Records of batched runs carry ``batched: N`` (the rows stepped together) and, as
``wall_time_s``, the batch's wall time divided by N.

**Lockstep groups** (``batch_groups(..., lockstep=True)``): runs of a *vectorized* Python law
(``vectorized = True``, docs/laws.md "Writing a fast law") that share the batch key above, the
law and its settings, and every agent's context (:func:`mjbench.laws.vectorized.context_key`)
step together in :class:`mjbench.batch.lockstep.Lockstep`, up to :data:`LOCKSTEP_ROWS` a group,
in this process: the law is called once per agent per tick for the whole group, the kernel does
the rest. Their outcomes are what the worker processes give (tests/test_lockstep.py); their
records also carry ``lockstep: true``. A group that raises (the law's error, MuJoCo's) goes to
the worker processes run by run, where each run reports its own error. Runs of
``controller.implementation`` other than ``auto`` are never put in a lockstep group (alone,
``fast`` refuses a Python law and ``reference`` asks for the Python dispatcher).
"""

from __future__ import annotations

import json
import math
import os
import socket
import time
from datetime import datetime, timezone
from typing import Callable

from mjbench.errors import MjbenchInputError
from mjbench.sweep.outcome import finished_outcome

ROWS_PER_THREAD = 4  # a batch holds 4 runs per thread: enough to keep the threads busy (the cost per
# sim-step is flat from 8 runs up, docs/performance.md), few enough that an interrupt loses little
LOCKSTEP_ROWS = 16  # a lockstep group's runs: the law's per-tick cost is shared by the rows (per
# run-step 31 / 21 / 15 / 13 us for 4 / 8 / 16 / 32 rows, docs/performance.md), and 16 is most of the gain


def batch_groups(tasks: list, *, rows: int = 8, thesis: bool = True, lockstep: bool = False,
                 lockstep_rows: int = LOCKSTEP_ROWS) -> tuple[list[list], list]:
    """(groups of tasks to step together, the tasks for worker processes), each in the given
    order: ``thesis`` groups of at most ``rows`` thesis-law runs for ``mujoco.batch``,
    ``lockstep`` groups of at most ``lockstep_rows`` runs of a vectorized law, of nearly equal
    sizes (module docstring; :func:`is_lockstep` tells which a group is)."""
    try:
        from mjbench.fast.build import load_kernel

        load_kernel()
    except Exception:  # noqa: BLE001 - no compiler, no kernel: every run goes to the processes
        return [], list(tasks)
    from mjbench.runner import check_design

    keyed: dict[tuple, list] = {}
    rest = []
    sizes_of: dict[str, tuple] = {}
    for task in tasks:
        s = task.scenario
        path = _path_of(s)
        if not ((path == "thesis" and thesis) or (path == "lockstep" and lockstep)):
            rest.append(task)  # the batch builds the thesis law only; other laws run in the processes
            continue
        try:
            check_design(s)
        except MjbenchInputError:
            rest.append(task)
            continue
        key = _batch_key(s, sizes_of)
        keyed.setdefault((path, key if path == "thesis" else key + _lockstep_key(s)), []).append(task)
    groups = []
    for (path, _), group in keyed.items():
        if len(group) < 2:
            rest.extend(group)
        elif path == "thesis":
            groups += [group[k : k + rows] for k in range(0, len(group), rows)]
        else:
            groups += _split(group, max(1, lockstep_rows))
    order = {id(task): k for k, task in enumerate(tasks)}
    rest.sort(key=lambda task: order[id(task)])
    return groups, rest


def _split(group: list, rows: int) -> list[list]:
    """``group`` in as few consecutive parts of at most ``rows`` as it takes, of sizes differing
    by one at most (17 runs in rows of 16: 9 and 8, not 16 and 1)."""
    parts = math.ceil(len(group) / rows)
    size, extra = divmod(len(group), parts)
    out, start = [], 0
    for k in range(parts):
        stop = start + size + (1 if k < extra else 0)
        out.append(group[start:stop])
        start = stop
    return out


def is_lockstep(group: list) -> bool:
    """Whether a group of :func:`batch_groups` is a lockstep group (else a thesis batch)."""
    return bool(group) and _path_of(group[0].scenario) == "lockstep"


def _path_of(scenario) -> str:
    """"thesis" (mujoco.batch can run it), "lockstep" (a vectorized law), or "" (the processes)."""
    controller = scenario.controller
    if controller.implementation == "reference" or scenario.safety.filter.draws_range_noise:
        # a filter with range-sensor noise runs on the reference dispatcher only (numpy's generator)
        return ""
    if controller.law == "thesis" and not controller.law_settings:
        return "thesis"
    if controller.implementation != "auto":
        return ""
    from mjbench.laws.registry import get_law
    from mjbench.laws.vectorized import is_vectorized

    try:
        return "lockstep" if is_vectorized(get_law(controller.law)) else ""
    except MjbenchInputError:  # an unknown law: its worker reports it
        return ""


def _lockstep_key(scenario) -> str:
    """What else runs of one lockstep group share: the law, its settings, every agent's context."""
    from mjbench.laws.build import agent_contexts
    from mjbench.laws.vectorized import context_key

    contexts = tuple(context_key(c) for c in agent_contexts(scenario).values())
    return json.dumps([scenario.controller.law, dict(scenario.controller.law_settings)], sort_keys=True) + repr(contexts)


def _batch_key(scenario, sizes_of: dict) -> str:
    """Runs with equal keys can share a batch (see :class:`mjbench.batch.MonteCarlo`)."""
    from mjbench.batch.montecarlo import _plant_key
    from mjbench.platform.builder import build_plant
    from mjbench.scenario.parts import plant_parts

    plant_key = _plant_key(scenario)
    if plant_key not in sizes_of:
        m = build_plant(plant_parts(scenario)).model
        sizes_of[plant_key] = (m.nq, m.nv, m.nu, m.na, m.nbody, m.ngeom, m.njnt, m.ntendon, m.nsensor)
    return json.dumps([scenario.duration, scenario.physics.timestep_s, scenario.control.period_s,
                       scenario.outputs.record_period_s, scenario.safety.check_period_s, sizes_of[plant_key]])


def run_batched(group: list, on_result: Callable[[dict], None], *, nthread: int) -> list:
    """Step the group's runs together (one ``mujoco.batch``, or in lockstep for a lockstep
    group) and hand each outcome to ``on_result``. Returns the tasks the group could not take
    (refused or abandoned as a whole), for the worker processes."""
    lockstep = is_lockstep(group)
    started_at = datetime.now(timezone.utc).isoformat(timespec="seconds")
    start = time.perf_counter()
    try:
        # batch_groups already ran every run's design checks
        scenarios = [task.scenario for task in group]
        if lockstep:
            from mjbench.batch.lockstep import Lockstep

            runs = Lockstep(scenarios, check_design=False).run()
        else:
            from mjbench.batch import MonteCarlo

            runs = MonteCarlo(scenarios, nthread=nthread, check_design=False).run_monitored()
    except Exception:  # noqa: BLE001 - the group was refused (the checks, MuJoCo, the law's error): each run goes to a worker
        return list(group)
    wall = time.perf_counter() - start
    from mjbench.sweep.store import signals_held

    with signals_held():  # a Ctrl-C now lands after the whole batch is recorded, not halfway
        _hand_over(group, runs, on_result, started_at, wall, {"lockstep": True} if lockstep else {})
    return []


def run_groups(groups: list, on_result: Callable[[dict], None], *, jobs: int) -> list:
    """Step every group of :func:`batch_groups` in this process and hand each outcome to
    ``on_result``: thesis batches on ``jobs`` threads, lockstep groups one after the other.
    Returns the tasks left for the worker processes.

    Lockstep groups are not spread over processes: the law's per-tick cost is shared by a
    group's rows, so one group of 8 beat two groups of 4 in two worker processes here (20 s
    runs, 2 shared cores: 5.2-6.6 s against 11.4-12.9 s, docs/performance.md)."""
    rest: list = []
    for group in groups:
        rest += run_batched(group, on_result, nthread=jobs if not is_lockstep(group) else 1)
    return rest


def _hand_over(group: list, runs, on_result: Callable[[dict], None], started_at: str, wall: float,
               extra: dict) -> None:
    for task, run in zip(group, runs):
        outcome = {"run_id": task.run_id, "started_at": started_at, "host": socket.gethostname(), "pid": os.getpid()}
        if run.status == "failed":
            outcome.update(status="failed", error=run.reason)
        else:
            outcome.update(finished_outcome(run.metrics, run.metrics["ended"], run.steps))
        outcome.update(wall_time_s=round(wall / len(group), 3), batched=len(group), **extra)
        on_result(outcome)
