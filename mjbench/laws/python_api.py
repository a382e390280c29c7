"""Run scenarios from scripts and notebooks, with a law given by name, class or instance.

``run`` gives the same :class:`~mjbench.runner.RunResult` and, with ``out``, the same run
folder as ``mjbench run`` (run.mcap, metrics.json, timeseries.npz, design.json, scenario.yaml,
run.json, figures/). ``compare`` gives the arms of ``mjbench compare``.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from os import PathLike
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from mjbench.laws.api import Law
    from mjbench.laws.arms import Arm
    from mjbench.runner import RunResult
    from mjbench.scenario.schema import Scenario


def _scenario(scenario, overrides):
    from mjbench.scenario import load_scenario
    from mjbench.scenario.schema import Scenario

    if isinstance(scenario, Scenario):
        if overrides:
            raise ValueError("overrides apply to a scenario file; pass the path, or change the Scenario with model_copy")
        return scenario
    return load_scenario(Path(scenario), list(overrides))


def run(scenario: Scenario | str | PathLike, *, law: str | type[Law] | Law | None = None,
        out: str | PathLike | None = None, overrides: Iterable[str] = (), figures: bool = True,
        progress: bool | None = False) -> RunResult:
    """Run one scenario (a Scenario or a YAML path, with ``--set`` style ``overrides``).

    Args:
        law: a registered law name, a :class:`~mjbench.laws.api.Law` subclass (built with no
            settings), or a configured instance (deep-copied for every agent, so it is never
            changed and nothing leaks between runs); default the scenario's ``controller.law``.
        out: a folder to write the run folder the CLI writes (with the MCAP log); None: no files.
        figures: also write the figures (with ``out``).

    Returns:
        the RunResult (``metrics``, ``series`` with the law's fields, ``events``, ...).
    """
    from mjbench.runner import run_scenario

    scenario = _scenario(scenario, overrides)
    if out is None:
        return run_scenario(scenario, law=law, progress=progress)
    from mjbench.io.logged import LOG_NAME
    from mjbench.io.mcap_log import McapSink
    from mjbench.io.report import write_run

    out = Path(out)
    result = run_scenario(scenario, law=law, progress=progress, sinks=(McapSink(out / LOG_NAME),))
    write_run(out, result, figures=figures)
    return result


def compare(scenario: Scenario | str | PathLike, *, arms: str | Sequence[Arm] | None = None,
            out: str | PathLike | None = None, overrides: Iterable[str] = (), jobs: int = 2,
            figures: bool = True) -> dict[str, RunResult]:
    """The arms of ``mjbench compare`` (an ``--arms`` string or a list of
    :class:`~mjbench.laws.arms.Arm`; default adaptive_off, adaptive_on) -> {label: RunResult};
    with ``out`` also comparison.json and the folders and figures of the CLI."""
    scenario = _scenario(scenario, overrides)
    if out is None:
        from mjbench.runner import compare as compare_runs

        return compare_runs(scenario, jobs=jobs, progress=False, arms=arms)
    from mjbench.io.logged import compare_logged

    return compare_logged(scenario, Path(out), jobs=jobs, progress=False, arms=arms, write=True, figures=figures)
