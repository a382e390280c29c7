"""Run single simulations for a tuning study: in this process, in local worker processes, or as Ray tasks.

The study decides which run comes next (a trial's runs in order, so that a trial can be pruned
after its first ones); the pool only runs what it is given, at most ``jobs`` at a time, and
hands back each outcome as it finishes. Every run goes through
:func:`mjbench.sweep.executors.execute_run`, as in a sweep or a suite, so a run gives the same
numbers wherever it runs. Only the main process touches the Optuna storage: Ray workers run
simulations and return outcomes (a SQLite file is not safe to share between machines).
"""

from __future__ import annotations

import collections
import logging

from mjbench.sweep.executors import RunTask, execute_run, lost_outcome


class LocalPool:
    """``jobs`` == 1: runs in this process, one per :meth:`wait`; else a spawned process pool."""

    kind = "local"

    def __init__(self, jobs: int):
        self.jobs = max(1, int(jobs))
        self._queue: collections.deque = collections.deque()
        self._futures: dict = {}
        self._pool = None
        if self.jobs > 1:
            import multiprocessing
            from concurrent.futures import ProcessPoolExecutor

            from mjbench.sweep.executors import _worker_init

            self._pool = ProcessPoolExecutor(max_workers=self.jobs, mp_context=multiprocessing.get_context("spawn"),
                                             initializer=_worker_init)

    @property
    def free(self) -> int:
        """How many more runs may be submitted now."""
        return self.jobs - (len(self._queue) if self._pool is None else len(self._futures))

    def submit(self, key, task: RunTask) -> None:
        if self._pool is None:
            self._queue.append((key, task))
        else:
            self._futures[self._pool.submit(execute_run, task)] = (key, task)

    def wait(self, timeout: float = 0.5) -> list[tuple[object, dict]]:
        """The (key, outcome) of the runs that finished (waits up to ``timeout`` s for one)."""
        if self._pool is None:
            if not self._queue:
                return []
            from mjbench.runner import RunInterrupted

            key, task = self._queue.popleft()
            try:
                return [(key, execute_run(task))]
            except RunInterrupted:
                raise KeyboardInterrupt from None
        from concurrent.futures import FIRST_COMPLETED, wait

        done, _ = wait(list(self._futures), timeout=timeout, return_when=FIRST_COMPLETED)
        out = []
        for future in done:
            key, task = self._futures.pop(future)
            try:
                outcome = future.result()
            except Exception as error:  # the worker died: the run is lost, the study reruns it
                outcome = lost_outcome(task, error)
            out.append((key, outcome))
        return out

    def close(self, *, interrupted: bool = False) -> None:
        if self._pool is None:
            return
        if interrupted:
            from mjbench.sweep.executors import _stop_pool

            _stop_pool(self._pool)
        else:
            self._pool.shutdown(wait=True)


class RayPool:
    """Ray tasks of one CPU each, on the Ray of this process, ``address``, or a local Ray of ``jobs`` CPUs."""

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
            except Exception as error:  # a worker or node died
                outcome = lost_outcome(task, error)
            out.append((key, outcome))
        return out

    def close(self, *, interrupted: bool = False) -> None:
        import ray

        if interrupted and not self._started_here:
            for ref in self._refs:
                ray.cancel(ref)
        if self._started_here:
            ray.shutdown()


def make_pool(executor: str, jobs: int, address: str | None = None):
    """The pool of ``executor`` (``local`` or ``ray``)."""
    return RayPool(jobs, address) if executor == "ray" else LocalPool(jobs)
