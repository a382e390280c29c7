"""``mjbench tune``: the same tuning budget for every law, on a suite's train split (docs/laws.md, "Tuning").

:mod:`~mjbench.tune.space` (a law's declared tunables as an Optuna search space),
:mod:`~mjbench.tune.pool` (runs in local worker processes or on Ray),
:mod:`~mjbench.tune.study` (the seeded, batched, resumable study in ``DIR/study.db``),
:mod:`~mjbench.tune.outputs` (``tuned.yaml``, ``trials.csv``, ``history.png``),
:mod:`~mjbench.tune.cli` (the command).
"""
