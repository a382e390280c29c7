"""The scenario of a learning environment: a Scenario, a file or a built-in name, an episode length.

Shared by :mod:`mjbench.envs.parallel` and :mod:`mjbench.envs.gymnasium_env` (each an optional
extra, so neither imports the other).
"""

from __future__ import annotations

import math

import pydantic

from mjbench.errors import MjbenchInputError
from mjbench.scenario.schema import Scenario


def resolve_scenario(scenario, overrides=(), duration_s: float | None = None) -> Scenario:
    """``scenario`` (a :class:`Scenario`, a scenario file or a built-in name such as ``"paper"``)
    with ``overrides`` (``key=value`` strings, as ``--set``; files and names only) and, if given,
    ``duration`` = ``duration_s``: validated again, with the analysis window moved to start at 0
    (and to end at the new end) when it would not fit, so a short episode of the paper
    experiment is a valid scenario (its log reads back) with the runner's window."""
    if isinstance(scenario, Scenario):
        if overrides:
            raise MjbenchInputError("overrides apply to a scenario file or built-in name, not to a Scenario object")
        resolved = scenario
    else:
        from mjbench.scenario import load_scenario

        resolved = load_scenario(scenario, list(overrides or ()))
    if duration_s is None:
        return resolved
    if not (isinstance(duration_s, (int, float)) and math.isfinite(duration_s) and duration_s > 0.0):
        raise MjbenchInputError(f"duration_s must be a positive number of seconds, got {duration_s!r}")
    document = resolved.model_dump()
    document["duration"] = float(duration_s)
    analysis = dict(document["analysis"])
    if analysis.get("window_end_s") is not None and analysis["window_end_s"] > duration_s:
        analysis["window_end_s"] = None
    end = analysis["window_end_s"] if analysis.get("window_end_s") is not None else float(duration_s)
    if analysis["window_start_s"] >= end:
        analysis["window_start_s"] = 0.0
    document["analysis"] = analysis
    try:
        return Scenario.model_validate(document)
    except pydantic.ValidationError as error:
        problems = "; ".join(e["msg"] for e in error.errors())
        raise MjbenchInputError(f"scenario {resolved.name!r} with duration_s = {duration_s}: {problems}") from None


__all__ = ["resolve_scenario"]
