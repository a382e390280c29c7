"""``mjbench tune``: the same tuning budget for every law, on a suite's train split (docs/laws.md, "Tuning").

:mod:`~mjbench.tune.space` (a law's declared tunables as an Optuna search space),
:mod:`~mjbench.tune.pool` (runs in local worker processes or on Ray),
:mod:`~mjbench.tune.study` (the seeded, batched, resumable study in ``DIR/study.db``),
:mod:`~mjbench.tune.outputs` (``tuned.yaml``, ``trials.csv``, ``history.png``),
:mod:`~mjbench.tune.cli` (the command).

From Python: ``tune(prepare(suite, law), out, trials=40)`` (needs the ``tune`` extra, Optuna).
The names load on first use.
"""

from mjbench._exports import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(__name__, {
    "prepare": "mjbench.tune.study:prepare",
    "TuneSetup": "mjbench.tune.study:TuneSetup",
    "tune": "mjbench.tune.study:tune",
})
