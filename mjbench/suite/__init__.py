"""Benchmark suites: every law of a suite over every scenario of it, with seeds; a leaderboard.

``mjbench suite SUITE.yaml`` (docs/laws.md): :mod:`~mjbench.suite.schema` (the file),
:mod:`~mjbench.suite.plan` (the runs), :mod:`~mjbench.suite.leaderboard` (the tables and
figure), run on the sweep machinery (:mod:`mjbench.sweep.executors`, resumable
``runs.jsonl``, local processes or Ray).

From Python: ``run_suite(load_suite_plan(path, split="test"), out)``; ``add_policy`` puts a
policy on a suite's leaderboard (docs/learning.md). The names load on first use.
"""

from mjbench._exports import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(__name__, {
    "read_suite": "mjbench.suite.plan:read_suite",
    "load_suite_plan": "mjbench.suite.plan:load_suite_plan",
    "SuitePlan": "mjbench.suite.plan:SuitePlan",
    "run_suite": "mjbench.suite.run:run_suite",
    "add_policy": "mjbench.suite.policies:add_policy",
})
