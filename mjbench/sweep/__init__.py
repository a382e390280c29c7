"""Parameter sweeps over a base scenario: plan (stable run ids), executors (local processes, Ray),
an append-only store that makes a sweep resumable, and a summary with 95 % intervals.

See docs/sweeps.md. ``load_plan(path)`` expands a sweep file; ``run_sweep(plan, out)`` runs it.

The names below are imported on first use (PEP 562), so that ``import mjbench.sweep.cli``
(the ``mjbench sweep`` parser) does not load MuJoCo, scipy and pydantic.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

__all__ = ["RunSpec", "SweepPlan", "SweepResult", "load_plan", "run_sweep"]

_WHERE = {
    "RunSpec": "mjbench.sweep.plan",
    "SweepPlan": "mjbench.sweep.plan",
    "load_plan": "mjbench.sweep.plan",
    "SweepResult": "mjbench.sweep.run",
    "run_sweep": "mjbench.sweep.run",
}

if TYPE_CHECKING:
    from mjbench.sweep.plan import RunSpec, SweepPlan, load_plan
    from mjbench.sweep.run import SweepResult, run_sweep


def __getattr__(name: str):
    if name in _WHERE:
        value = getattr(importlib.import_module(_WHERE[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
