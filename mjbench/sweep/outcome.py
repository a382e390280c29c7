"""The outcome record of a sweep run that ran (to its end or to a stop), from its metrics
object: shared by the worker processes (:mod:`mjbench.sweep.executors`) and the batched
path (:mod:`mjbench.sweep.batched`), which both sit above it."""

from __future__ import annotations

import math
from collections import Counter


def finished_outcome(metrics_object: dict, ended: dict, steps: int) -> dict:
    """The outcome fields of a run that ran (to its end or to a stop), from its metrics object."""
    metrics = {"window_s": list(metrics_object["window_s"]), "agents": metrics_object["agents"]}
    metrics, bad = _finite_or_none(metrics)
    if ended["state"] == "stopped":
        status = "diverged" if "non-finite" in ended["reason"] else "stopped"
        error = ended["reason"]
    elif bad:
        status, error = "diverged", "non-finite metrics: " + ", ".join(bad[:4]) + (" ..." if len(bad) > 4 else "")
    else:
        status, error = "ok", ""
    out = dict(status=status, error=error, metrics=metrics, ended=ended,
               events=dict(Counter(e["kind"] for e in metrics_object.get("events", []))),
               sim_time_s=ended["time_s"], steps=steps)
    chosen = metrics_object.get("safety_filter")
    if chosen:
        out["safety_filter"] = safety_filter_totals(chosen)
    return out


def safety_filter_totals(report: dict) -> dict:
    """A run's safety-filter totals over its agents (from metrics.json's ``safety_filter``):
    ``interventions_time_s`` (s, summed over agents), ``interventions_integral_v_s`` (V s),
    ``interventions_episodes`` and the smallest ``min_end_margin_m`` / ``min_spacing_m`` (m)."""
    agents = report.get("agents") or {}

    def smallest(key):
        values = [a[key] for a in agents.values() if a.get(key) is not None]
        return min(values) if values else None
    return {
        "interventions_time_s": float(sum(a["interventions_time_s"] for a in agents.values())),
        "interventions_integral_v_s": float(sum(a["interventions_integral_v_s"] for a in agents.values())),
        "interventions_episodes": int(report.get("interventions_episodes", 0)),
        "min_end_margin_m": smallest("min_end_margin_m"),
        "min_spacing_m": smallest("min_spacing_m"),
    }


def _finite_or_none(metrics: dict) -> tuple[dict, list[str]]:
    """Replace non-finite floats by None (JSON has no NaN); return the names of those replaced."""
    bad: list[str] = []
    agents = {}
    for agent, values in metrics["agents"].items():
        clean = {}
        for name, value in values.items():
            if isinstance(value, float) and not math.isfinite(value):
                bad.append(f"{agent}.{name}")
                value = None
            clean[name] = value
        agents[agent] = clean
    return {"window_s": metrics["window_s"], "agents": agents}, bad
