"""Run single simulations for a sweep, a suite or a tuning study: in local worker processes,
or as Ray tasks on a cluster.

Both pools (:class:`LocalPool`: :class:`mjbench.workers.WorkerPool`; :class:`RayPool`) call
the same :func:`execute_run` on the same pickled scenario, so a run gives bit-identical metrics
wherever it runs, and hand back every outcome in the main process as soon as that run finishes
(the store appends it to ``runs.jsonl`` at once). A run that raises, diverges or is stopped by
a monitor is an outcome like any other; only a worker that dies (killed, out of memory, a lost
node) gives ``status: lost``, to the runs in flight with it (the local pool holds no more runs
than workers; the runs after them go to fresh workers). Ctrl-C or SIGTERM follows the pool's one signal rule
(:mod:`mjbench.workers`): the workers are stopped at once, the runs not finished are cancelled
and not recorded, and ``KeyboardInterrupt`` goes on up.
"""

from __future__ import annotations

import collections
import logging
import os
import socket
import time
import traceback
from dataclasses import dataclass
from datetime import datetime, timezone
from typing import Callable, Iterable

from mjbench.errors import MjbenchInputError
from mjbench.scenario.schema import Scenario
from mjbench.sweep.outcome import finished_outcome as _finished

EXECUTORS = ("local", "ray")


@dataclass(frozen=True)
class RunTask:
    """What a worker needs: the run id and the scenario to run."""

    run_id: str
    scenario: Scenario


def execute_run(task: RunTask) -> dict:
    """Run one scenario and return its outcome (never raises for a failed run).

    ``status`` is ``ok`` (completed, every metric finite), ``diverged`` (a non-finite state or
    metric), ``stopped`` (a run monitor ended it: ``safety.on_failure: stop``) or ``failed``
    (an exception, a design check refused); ``error`` says why for all but ``ok``.
    """
    from mjbench.runner import RunInterrupted, run_scenario

    started_at = datetime.now(timezone.utc).isoformat(timespec="seconds")
    start = time.perf_counter()
    outcome = {"run_id": task.run_id, "started_at": started_at, "host": socket.gethostname(), "pid": os.getpid()}
    try:
        result = run_scenario(task.scenario, progress=False)
    except RunInterrupted:  # Ctrl-C or SIGTERM: not an outcome; the run is not recorded
        raise KeyboardInterrupt from None
    except MjbenchInputError as error:
        outcome.update(status="failed", error=_one_line(str(error)))
    except Exception as error:  # a failing run is recorded, and the sweep goes on
        outcome.update(status="failed", error=_describe_exception(error))
    else:
        outcome.update(_finished(result.metrics, result.ended, result.steps))
    outcome["wall_time_s"] = round(time.perf_counter() - start, 3)
    return outcome


def lost_outcome(task: RunTask, error: BaseException) -> dict:
    """The outcome of a run whose worker died: not the simulation's fault, so it is retried on resume."""
    return {"run_id": task.run_id, "status": "lost", "error": _describe_exception(error),
            "started_at": datetime.now(timezone.utc).isoformat(timespec="seconds"), "wall_time_s": None}


def check_executor(executor: str, *, address: str | None, jobs: int, limit: int | None = None) -> None:
    """Refuse bad executor options (and a bad ``--limit``) before anything is written."""
    if limit is not None and limit < 1:
        raise MjbenchInputError(f"--limit {limit}: give a number of runs >= 1")
    if executor not in EXECUTORS:
        raise MjbenchInputError(f"--executor {executor!r}: choose one of {', '.join(EXECUTORS)}")
    if not 1 <= jobs <= 512:
        raise MjbenchInputError(f"--jobs {jobs}: give a number of worker processes from 1 to 512")
    if address is not None and executor != "ray":
        raise MjbenchInputError("--address is the Ray cluster to use; it needs --executor ray")
    if executor == "ray":
        try:
            import ray  # noqa: F401
        except ImportError:
            raise MjbenchInputError(
                "--executor ray: Ray is not installed; pip install 'ray>=2.9' (or the mjbench 'ray' extra)"
            ) from None


def run_tasks(tasks: Iterable[RunTask], on_result: Callable[[dict], None], *, executor: str = "local",
              jobs: int = 2, address: str | None = None, batch: bool = True, lockstep: bool = True) -> None:
    """Run every task with the chosen executor; ``on_result(outcome)`` as each finishes.
    Local only, first in this process (:mod:`mjbench.sweep.batched`): ``batch``, the thesis-law
    runs that can share a ``mujoco.batch`` (``jobs`` threads); ``lockstep``, the runs of a
    vectorized Python law in lockstep groups (one call of the law per tick for a group). Then
    the rest in the pool. Each run's outcome is the same whichever path it took."""
    tasks = list(tasks)
    if (batch or lockstep) and executor == "local" and tasks:
        from mjbench.sweep.batched import ROWS_PER_THREAD, batch_groups, run_groups

        groups, rest = batch_groups(tasks, rows=max(2, ROWS_PER_THREAD * jobs), thesis=batch, lockstep=lockstep)
        tasks = rest + run_groups(groups, on_result, jobs=jobs)
    queue = collections.deque(tasks)
    with make_pool(executor, jobs, address) as pool:
        while queue or pool.pending:
            # local: no more runs in the pool than workers, so that a worker that dies takes only
            # the runs in flight with it (the rest go to fresh workers); Ray schedules them all
            while queue and (pool.free > 0 or pool.kind == "ray"):
                task = queue.popleft()
                pool.submit(task.run_id, task)
            for _, outcome in pool.wait(0.5):
                on_result(outcome)


class LocalPool:
    """:func:`execute_run` in ``jobs`` worker processes (``jobs`` 1: in this process), through
    :class:`mjbench.workers.WorkerPool` and its signal rule. A context manager (an exception
    leaving it stops the workers at once)."""

    kind = "local"

    def __init__(self, jobs: int):
        from mjbench.runner import RUNNER_MODULES
        from mjbench.workers import WorkerPool

        self.jobs = max(1, int(jobs))
        self._tasks: dict = {}
        self._pool = WorkerPool(self.jobs, preload=RUNNER_MODULES).__enter__()

    def __enter__(self) -> LocalPool:
        return self

    def __exit__(self, kind, error, trace) -> None:
        self.close(interrupted=kind is not None)

    @property
    def pending(self) -> int:
        """Runs submitted and not yet handed back."""
        return self._pool.pending

    @property
    def free(self) -> int:
        """How many more runs may be submitted now."""
        return self._pool.free

    def submit(self, key, task: RunTask) -> None:
        self._tasks[key] = task
        self._pool.submit(key, execute_run, task)

    def wait(self, timeout: float = 0.5) -> list[tuple[object, dict]]:
        """The (key, outcome) of the runs that finished (waits up to ``timeout`` s for one)."""
        out = []
        for done in self._pool.wait(timeout):
            task = self._tasks.pop(done.key)
            # the worker died (killed, out of memory), or the task could not travel: lost, rerun on resume
            out.append((done.key, lost_outcome(task, done.error) if done.error is not None else done.value))
        return out

    def close(self, *, interrupted: bool = False) -> None:
        """End the workers: at once when ``interrupted`` (runs in flight are not waited for)."""
        self._pool.__exit__(KeyboardInterrupt if interrupted else None, None, None)


class RayPool:
    """Ray tasks of one CPU each, on the Ray of this process, ``address`` (``auto``,
    ``ray://host:10001``, ``host:6379``), or a local Ray of ``jobs`` CPUs started here. Cluster
    nodes need mjbench (same version) installed. Closing after an interruption cancels this
    pool's tasks on a cluster that outlives this process; a local Ray is shut down with its workers."""

    kind = "ray"

    def __init__(self, jobs: int, address: str | None = None):
        import ray

        self.jobs = max(1, int(jobs))
        self._started_here = False
        if not ray.is_initialized():
            if address:
                ray.init(address=address, logging_level=logging.WARNING, log_to_driver=False)
            else:
                ray.init(num_cpus=self.jobs, include_dashboard=False, logging_level=logging.WARNING, log_to_driver=False)
            self._started_here = True
        self._remote = ray.remote(num_cpus=1, max_retries=0)(execute_run)
        self._refs: dict = {}

    def __enter__(self) -> RayPool:
        return self

    def __exit__(self, kind, error, trace) -> None:
        self.close(interrupted=kind is not None)

    @property
    def pending(self) -> int:
        return len(self._refs)

    @property
    def free(self) -> int:
        return self.jobs - len(self._refs)

    def submit(self, key, task: RunTask) -> None:
        self._refs[self._remote.remote(task)] = (key, task)

    def wait(self, timeout: float = 0.5) -> list[tuple[object, dict]]:
        import ray

        if not self._refs:
            return []
        ready, _ = ray.wait(list(self._refs), num_returns=1, timeout=timeout)
        out = []
        for ref in ready:
            key, task = self._refs.pop(ref)
            try:
                outcome = ray.get(ref)
            except Exception as error:  # a worker or node died: retried on resume
                outcome = lost_outcome(task, error)
            out.append((key, outcome))
        return out

    def close(self, *, interrupted: bool = False) -> None:
        import ray

        if interrupted and not self._started_here:  # a cluster outlives this process: stop this pool's tasks
            for ref in self._refs:
                ray.cancel(ref)  # not force=True: that can abort the driver (Ray 2.60)
        self._refs = {}
        if self._started_here:
            self._started_here = False
            ray.shutdown()


def make_pool(executor: str, jobs: int, address: str | None = None):
    """The pool of ``executor`` (``local`` or ``ray``), a context manager."""
    return RayPool(jobs, address) if executor == "ray" else LocalPool(jobs)


def _describe_exception(error: BaseException) -> str:
    frames = traceback.extract_tb(error.__traceback__)
    where = f" (at {os.path.basename(frames[-1].filename)}:{frames[-1].lineno})" if frames else ""
    return _one_line(f"{type(error).__name__}: {error}") + where


def _one_line(text: str) -> str:
    return " ".join(text.split())[:2000]
