"""Parameter sweeps over a base scenario: plan (stable run ids), executors (local processes, Ray),
an append-only store that makes a sweep resumable, and a summary with 95 % intervals.

See docs/sweeps.md. ``load_plan(path)`` expands a sweep file; ``run_sweep(plan, out)`` runs it.

The names below are imported on first use, so that ``import mjbench.sweep.cli``
(the ``mjbench sweep`` parser) does not load MuJoCo, scipy and pydantic.
"""

from mjbench._exports import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(__name__, {
    "RunSpec": "mjbench.sweep.plan:RunSpec",
    "SweepPlan": "mjbench.sweep.plan:SweepPlan",
    "load_plan": "mjbench.sweep.plan:load_plan",
    "SweepResult": "mjbench.sweep.run:SweepResult",
    "run_sweep": "mjbench.sweep.run:run_sweep",
})
