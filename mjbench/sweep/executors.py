"""Run a sweep's runs: in local worker processes, or as Ray tasks on a cluster.

Both executors call the same :func:`execute_run` on the same pickled scenario, so a run gives
bit-identical metrics wherever it runs. Each hands every outcome to ``on_result`` in the main
process as soon as that run finishes (the store appends it to ``runs.jsonl`` at once). A run
that raises, diverges or is stopped by a monitor is an outcome like any other; only a worker
that dies (killed, out of memory, a lost node) gives ``status: lost``. Ctrl-C (or SIGTERM)
stops the workers, cancels the runs not finished, and re-raises ``KeyboardInterrupt``.
"""

from __future__ import annotations

import os
import signal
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
    except RunInterrupted:
        raise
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


def check_executor(executor: str, *, address: str | None, jobs: int) -> None:
    """Refuse bad executor options before anything is written."""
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
              jobs: int = 2, address: str | None = None, batch: bool = True) -> None:
    """Run every task with the chosen executor; ``on_result(outcome)`` as each finishes."""
    tasks = list(tasks)
    if not tasks:
        return
    if executor == "ray":
        run_ray(tasks, on_result, jobs=jobs, address=address)
    else:
        run_local(tasks, on_result, jobs=jobs, batch=batch)


def run_local(tasks: list[RunTask], on_result: Callable[[dict], None], *, jobs: int = 2, batch: bool = True) -> None:
    """Batch what can share a ``mujoco.batch`` (``jobs`` threads; :mod:`mjbench.sweep.batched`),
    then the rest in this process (``jobs == 1``) or in a pool of ``jobs`` worker processes
    (spawned, so a worker never inherits this process' threads, MuJoCo callback or Ray client)."""
    if batch:
        from mjbench.sweep.batched import ROWS_PER_THREAD, batch_groups, run_batched

        groups, rest = batch_groups(tasks, rows=max(2, ROWS_PER_THREAD * jobs))
        for group in groups:
            rest += run_batched(group, on_result, nthread=jobs)
        tasks = rest
        if not tasks:
            return
    if jobs <= 1:
        from mjbench.runner import RunInterrupted

        for task in tasks:
            try:
                outcome = execute_run(task)
            except RunInterrupted:  # Ctrl-C inside the run: it is not recorded, and the sweep stops
                raise KeyboardInterrupt from None
            on_result(outcome)
        return
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    pool = ProcessPoolExecutor(max_workers=min(jobs, len(tasks)), mp_context=multiprocessing.get_context("spawn"),
                               initializer=_worker_init)
    try:
        futures = {pool.submit(execute_run, task): (position, task) for position, task in enumerate(tasks)}
        pending = set(futures)
        while pending:
            done, pending = wait(pending, timeout=0.5, return_when=FIRST_COMPLETED)
            for future in sorted(done, key=lambda f: futures[f][0]):
                try:
                    outcome = future.result()
                except Exception as error:  # the worker died (killed, out of memory): retried on resume
                    outcome = lost_outcome(futures[future][1], error)
                on_result(outcome)
    except BaseException:
        _stop_pool(pool)
        raise
    pool.shutdown(wait=True)


def _stop_pool(pool) -> None:
    """Stop the workers now: a 150 s run in flight is not waited for (it is not recorded; resume reruns it)."""
    terminate = getattr(pool, "terminate_workers", None)  # Python >= 3.14
    if terminate is not None:
        terminate()
    else:
        for process in list((getattr(pool, "_processes", None) or {}).values()):
            if process.is_alive():
                process.terminate()
    pool.shutdown(wait=True, cancel_futures=True)


def _worker_init() -> None:
    # Ctrl-C in a terminal reaches the whole process group: the main process decides, workers
    # must not print tracebacks of their own. SIGTERM (from _stop_pool) ends a worker at once.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def run_ray(tasks: list[RunTask], on_result: Callable[[dict], None], *, jobs: int = 2,
            address: str | None = None) -> None:
    """As Ray tasks (one CPU each). Uses the Ray already initialised in this process, else connects to
    ``address`` (``auto``, ``ray://host:10001``, ``host:6379``), else starts a local Ray with ``jobs`` CPUs.
    Cluster nodes need mjbench (same version) installed."""
    import logging

    import ray

    started_here = False
    if not ray.is_initialized():
        if address:
            ray.init(address=address, logging_level=logging.WARNING, log_to_driver=False)
        else:
            ray.init(num_cpus=jobs, include_dashboard=False, logging_level=logging.WARNING, log_to_driver=False)
        started_here = True
    try:
        remote = ray.remote(num_cpus=1, max_retries=0)(execute_run)
        refs = {remote.remote(task): task for task in tasks}
        pending = list(refs)
        try:
            while pending:
                ready, pending = ray.wait(pending, num_returns=1, timeout=0.5)
                for ref in ready:
                    try:
                        outcome = ray.get(ref)
                    except Exception as error:  # a worker or node died: retried on resume
                        outcome = lost_outcome(refs[ref], error)
                    on_result(outcome)
        except BaseException:
            if not started_here:  # a cluster outlives this process: stop its tasks of this sweep
                for ref in pending:
                    ray.cancel(ref)  # not force=True: that can abort the driver (Ray 2.60)
            raise  # a local Ray is shut down below, and its workers with it
    finally:
        if started_here:
            ray.shutdown()


def _describe_exception(error: BaseException) -> str:
    frames = traceback.extract_tb(error.__traceback__)
    where = f" (at {os.path.basename(frames[-1].filename)}:{frames[-1].lineno})" if frames else ""
    return _one_line(f"{type(error).__name__}: {error}") + where


def _one_line(text: str) -> str:
    return " ".join(text.split())[:2000]
