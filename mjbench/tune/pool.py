"""The pools that run single simulations for a tuning study (and for ``mjbench train``).

They are the sweep's and the suite's pools (:mod:`mjbench.sweep.executors`: local worker
processes through :class:`mjbench.workers.WorkerPool` and its one signal rule, or Ray tasks),
so a run gives the same numbers wherever it runs. The study decides which run comes next (a
trial's runs in order, so that a trial can be pruned after its first ones); the pool only runs
what it is given, at most ``jobs`` at a time, and hands back each outcome as it finishes. Only
the main process touches the Optuna storage: workers run simulations and return outcomes (a
SQLite file is not safe to share between machines).
"""

from __future__ import annotations

from mjbench.sweep.executors import LocalPool, RayPool, make_pool

__all__ = ["LocalPool", "RayPool", "make_pool"]
