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
"""

from __future__ import annotations

import json
import os
import socket
import time
from datetime import datetime, timezone
from typing import Callable

from mjbench.errors import MjbenchInputError
from mjbench.sweep.outcome import finished_outcome

ROWS_PER_THREAD = 4  # a batch holds 4 runs per thread: enough to keep the threads busy (the cost per
# sim-step is flat from 8 runs up, docs/performance.md), few enough that an interrupt loses little


def batch_groups(tasks: list, *, rows: int = 8) -> tuple[list[list], list]:
    """(groups of at most ``rows`` tasks to batch, the tasks for worker processes), each in
    the given order."""
    try:
        from mjbench.fast.build import load_kernel

        load_kernel()
    except Exception:  # noqa: BLE001 - no compiler, no kernel: every run goes to the processes
        return [], list(tasks)
    from mjbench.runner import check_design

    keyed: dict[str, list] = {}
    rest = []
    sizes_of: dict[str, tuple] = {}
    for task in tasks:
        s = task.scenario
        if s.controller.implementation == "reference" or s.controller.law != "thesis" or s.controller.law_settings:
            rest.append(task)  # the batch builds the thesis law only; other laws run in the processes
            continue
        try:
            check_design(s)
        except MjbenchInputError:
            rest.append(task)
            continue
        keyed.setdefault(_batch_key(s, sizes_of), []).append(task)
    groups = []
    for group in keyed.values():
        if len(group) < 2:
            rest.extend(group)
        else:
            groups += [group[k : k + rows] for k in range(0, len(group), rows)]
    order = {id(task): k for k, task in enumerate(tasks)}
    rest.sort(key=lambda task: order[id(task)])
    return groups, rest


def _batch_key(scenario, sizes_of: dict) -> str:
    """Runs with equal keys can share a batch (see :class:`mjbench.batch.MonteCarlo`)."""
    from mjbench.batch.montecarlo import _plant_key
    from mjbench.platform.builder import build_plant

    plant_key = _plant_key(scenario)
    if plant_key not in sizes_of:
        m = build_plant(scenario).model
        sizes_of[plant_key] = (m.nq, m.nv, m.nu, m.na, m.nbody, m.ngeom, m.njnt, m.ntendon, m.nsensor)
    return json.dumps([scenario.duration, scenario.physics.timestep_s, scenario.control.period_s,
                       scenario.outputs.record_period_s, scenario.safety.check_period_s, sizes_of[plant_key]])


def run_batched(group: list, on_result: Callable[[dict], None], *, nthread: int) -> list:
    """Step the group's runs in one batch and hand each outcome to ``on_result``. Returns the
    tasks the batch could not take (it refused them as a whole), for the worker processes."""
    from mjbench.batch import MonteCarlo

    started_at = datetime.now(timezone.utc).isoformat(timespec="seconds")
    start = time.perf_counter()
    try:
        # batch_groups already ran every run's design checks
        runs = MonteCarlo([task.scenario for task in group], nthread=nthread, check_design=False).run_monitored()
    except Exception:  # noqa: BLE001 - the batch refused the group (MonteCarlo's checks, MuJoCo): each run goes to a worker
        return list(group)
    wall = time.perf_counter() - start
    from mjbench.sweep.store import signals_held

    with signals_held():  # a Ctrl-C now lands after the whole batch is recorded, not halfway
        _hand_over(group, runs, on_result, started_at, wall)
    return []


def _hand_over(group: list, runs, on_result: Callable[[dict], None], started_at: str, wall: float) -> None:
    for task, run in zip(group, runs):
        outcome = {"run_id": task.run_id, "started_at": started_at, "host": socket.gethostname(), "pid": os.getpid()}
        if run.status == "failed":
            outcome.update(status="failed", error=run.reason)
        else:
            outcome.update(finished_outcome(run.metrics, run.metrics["ended"], run.steps))
        outcome.update(wall_time_s=round(wall / len(group), 3), batched=len(group))
        on_result(outcome)
