"""Benchmark suites: every law of a suite over every scenario of it, with seeds; a leaderboard.

``mjbench suite SUITE.yaml`` (docs/laws.md): :mod:`~mjbench.suite.schema` (the file),
:mod:`~mjbench.suite.plan` (the runs), :mod:`~mjbench.suite.leaderboard` (the tables and
figure), run on the sweep machinery (:mod:`mjbench.sweep.executors`, resumable
``runs.jsonl``, local processes or Ray).
"""
