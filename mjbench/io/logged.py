"""Runs that write their MCAP log as they go: one scenario, or the arms of a comparison.

The comparison arms run in the pool of :mod:`mjbench.workers`; each worker builds its own
:class:`McapSink` (sinks hold open files and cannot be pickled), so only the scenario and the
log path cross the process boundary. Stopping follows the pool's one signal rule: Ctrl-C or
SIGTERM to the main process stops the workers at once; an arm that had not finished is not
kept (its log and any file its worker was writing are removed, so no half-written file stays),
an arm that had finished keeps its finalized log, and ``KeyboardInterrupt`` goes on up with a
message that names both (the command line prints it on one line and exits 130).
"""

from __future__ import annotations

import sys
from pathlib import Path

LOG_NAME = "run.mcap"


def run_logged(scenario, log_path, *, progress: bool | None = None, progress_label: str | None = None,
               progress_line: int = 0):
    """``run_scenario`` with an :class:`McapSink` writing ``log_path``."""
    from mjbench.io.mcap_log import McapSink
    from mjbench.runner import run_scenario

    return run_scenario(scenario, progress=progress, sinks=(McapSink(log_path),),
                        progress_label=progress_label, progress_line=progress_line)


def _run_arm(scenario, log_path: str, progress: bool = False, label: str | None = None, line: int = 0):
    """One arm, logged (in a worker, or in this process with ``jobs`` 1); a stop by Ctrl-C or
    SIGTERM goes on as ``KeyboardInterrupt`` (the pool's signal rule)."""
    from mjbench.runner import RunInterrupted

    try:
        return run_logged(scenario, log_path, progress=progress, progress_label=label, progress_line=line)
    except RunInterrupted:
        raise KeyboardInterrupt from None


def _write_arm(folder: str, result) -> None:
    """An arm's run folder (metrics, time series, figures), written in a worker process."""
    from mjbench.io.report import write_run

    write_run(Path(folder), result)


def compare_logged(scenario, out_dir, *, jobs: int = 2, progress: bool | None = None, arms=None,
                   write_arms: bool = False, while_writing=None) -> dict:
    """The arms of :func:`mjbench.runner.compare` (default: adaptation off and on), each
    logging to OUT/ARM/run.mcap. ``write_arms``: also write each arm's run folder OUT/ARM
    (:func:`mjbench.io.report.write_run`), in the worker processes, while this process calls
    ``while_writing(results)`` (e.g. the side-by-side figures): the figures of the arms and of
    the comparison are drawn at the same time. Returns the results by arm label, in order.

    Raises:
        KeyboardInterrupt: on Ctrl-C or SIGTERM (module docstring: what is kept).
    """
    from mjbench.runner import RUNNER_MODULES, check_design, comparison_arms
    from mjbench.workers import WorkerPool

    arms = comparison_arms(scenario, arms)
    for arm in arms.values():
        check_design(arm)  # refuse before starting any process
    out = Path(out_dir)
    logs = {name: out / name / LOG_NAME for name in arms}
    jobs = min(jobs, len(arms))
    show = (sys.stderr.isatty() if progress is None else progress) if jobs > 1 else progress  # one bar per arm
    results: dict = {}
    try:
        with WorkerPool(jobs, preload=RUNNER_MODULES) as pool:
            for line, (name, arm) in enumerate(arms.items()):
                pool.submit(name, _run_arm, arm, str(logs[name]), show, name, line % jobs)
            for done in pool.results(ordered=True):
                results[done.key] = done.result()
            if write_arms:
                for name, result in results.items():
                    pool.submit(name, _write_arm, str(out / name), result)
            if while_writing is not None:
                while_writing(results)
            for done in pool.results():
                done.result()
    except KeyboardInterrupt:
        raise KeyboardInterrupt(_discard_unfinished(out, logs, results)) from None
    return results


def _discard_unfinished(out: Path, logs: dict, finished: dict) -> str:
    """Remove the logs of the arms that had not finished and the temporary files of writes cut
    short (:func:`mjbench.io.atomic.write_text_atomic` names them ``.NAME.*.tmp``); say what is kept."""
    for name, log in logs.items():
        if name not in finished:
            log.unlink(missing_ok=True)
    for name in logs:
        folder = out / name
        if folder.is_dir():
            for temporary in folder.rglob(".*.tmp"):
                temporary.unlink(missing_ok=True)
            if name not in finished and not any(folder.iterdir()):
                folder.rmdir()
    kept = [f"{name} finished (log {logs[name]})" for name in logs if name in finished]
    dropped = [name for name in logs if name not in finished]
    return "; ".join(kept + ([f"{', '.join(dropped)} did not finish and left no files"] if dropped else []))


__all__ = ["run_logged", "compare_logged", "LOG_NAME"]
