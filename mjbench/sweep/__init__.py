"""Parameter sweeps over a base scenario: plan (stable run ids), executors (local processes, Ray),
an append-only store that makes a sweep resumable, and a summary with 95 % intervals.

See docs/sweeps.md. ``load_plan(path)`` expands a sweep file; ``run_sweep(plan, out)`` runs it.
"""

from mjbench.sweep.plan import RunSpec, SweepPlan, load_plan
from mjbench.sweep.run import SweepResult, run_sweep

__all__ = ["RunSpec", "SweepPlan", "SweepResult", "load_plan", "run_sweep"]
