"""The one score every law is tuned on and ranked by (docs/laws.md, "The objective and the rank").

Per run r of a law (a scenario and a seed), against the baseline's run with the same scenario
and seed (:func:`mjbench.suite.leaderboard.run_summary` gives both numbers):

    score_r = FAILURE_PENALTY                          if the run failed
            = mean_i RMS(y_i - y0) / RMS_baseline(y_i - y0)   otherwise

A run *failed* when its monitors saw a pendulum past its limit, a cart on an end stop or two
carts touching (:data:`mjbench.adverse.kinds.ONSET_KINDS`), or when it did not complete
(stopped, diverged, raised). The score of a law on a set of runs is the mean of score_r:
1.0 is the baseline, lower is better, and one failed run in N adds at least
(FAILURE_PENALTY - 1) / N, more than any tracking gain can win back when N is small.

The rank (:func:`rank_key`): the lower fraction of failed runs first, then the lower score, then
the lower control energy; a law whose runs fail more often never ranks above one whose runs fail
less (a run with several failure events counts once: it failed).
"""

from __future__ import annotations

import math

FAILURE_PENALTY = 10.0
OBJECTIVE_TEXT = (f"mean over runs of score_r; score_r = {FAILURE_PENALTY:g} if the run failed (pendulum limit, end stop, "
                  "cart contact or an incomplete run), else the mean over agents of RMS(y_i - y0) / the baseline's "
                  "on the same scenario and seed (lower is better; the baseline scores 1)")
RANK_RULE_TEXT = ("rank: the lower fraction of failed runs first, then the lower score (the tuning objective: the mean RMS(y - y0) "
                  f"ratio with a failed run counted as {FAILURE_PENALTY:g}), then the lower control energy; "
                  "equal on all three: the same rank")


def run_failed(summary: dict) -> bool:
    """Whether one run's summary (:func:`~mjbench.suite.leaderboard.run_summary`) counts as a failure."""
    failures = summary.get("monitor_failures")
    return failures is None or failures > 0 or summary.get("rms_tracking_error_ratio") is None


def run_score(summary: dict) -> float:
    """score_r of one run (module docstring)."""
    if run_failed(summary):
        return FAILURE_PENALTY
    ratio = float(summary["rms_tracking_error_ratio"])
    return ratio if math.isfinite(ratio) else FAILURE_PENALTY


def mean_score(summaries) -> float | None:
    """The mean of score_r over runs; None for no runs."""
    scores = [run_score(s) for s in summaries]
    return sum(scores) / len(scores) if scores else None


def rank_key(failed_fraction: float | None, score: float | None, energy: float | None) -> tuple:
    """The sort key of a law (ascending = better): its fraction of failed runs, its score, its
    control energy (V^2 s); a missing number sorts last."""
    def last(value):
        return (value is None or not math.isfinite(value), value if value is not None and math.isfinite(value) else 0.0)
    return last(failed_fraction) + last(score) + last(energy)
