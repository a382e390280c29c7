"""Monte Carlo runs stepped together with ``mujoco.batch`` and the compiled controller.

* :class:`~mjbench.batch.montecarlo.MonteCarlo` / :func:`~mjbench.batch.montecarlo.run_batch`
* :mod:`mjbench.batch.variations`: overrides, seeds, random draws and grids of a scenario.
"""

from mjbench.batch.montecarlo import BatchResult, BatchRunResult, MonteCarlo, run_batch
from mjbench.batch.variations import grid, random_variations, with_overrides, with_seed

__all__ = [
    "BatchResult", "BatchRunResult", "MonteCarlo", "run_batch",
    "grid", "random_variations", "with_overrides", "with_seed",
]
