"""Monte Carlo runs stepped together with ``mujoco.batch`` and the compiled controller.

* :class:`~mjbench.batch.montecarlo.MonteCarlo` / :func:`~mjbench.batch.montecarlo.run_batch`
* :mod:`mjbench.batch.variations`: overrides, seeds, random draws and grids of a scenario.

The names load on first use.
"""

from mjbench._exports import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(__name__, {
    "BatchResult": "mjbench.batch.montecarlo:BatchResult",
    "BatchRunResult": "mjbench.batch.montecarlo:BatchRunResult",
    "MonteCarlo": "mjbench.batch.montecarlo:MonteCarlo",
    "run_batch": "mjbench.batch.montecarlo:run_batch",
    "grid": "mjbench.batch.variations:grid",
    "random_variations": "mjbench.batch.variations:random_variations",
    "with_overrides": "mjbench.batch.variations:with_overrides",
    "with_seed": "mjbench.batch.variations:with_seed",
})
