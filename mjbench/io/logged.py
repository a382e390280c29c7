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
               progress_line: int = 0, while_stepping=None):
    """``run_scenario`` with an :class:`McapSink` writing ``log_path``."""
    from mjbench.io.mcap_log import McapSink
    from mjbench.runner import run_scenario

    return run_scenario(scenario, progress=progress, sinks=(McapSink(log_path),),
                        progress_label=progress_label, progress_line=progress_line, while_stepping=while_stepping)


def _run_arm(scenario, log_path: str, progress: bool = False, label: str | None = None, line: int = 0,
             folder: str | None = None):
    """One arm, logged (in a worker, or in this process with ``jobs`` 1); with ``folder`` also
    its run folder but the figures (:func:`mjbench.io.report.write_run`). A stop by Ctrl-C or
    SIGTERM goes on as ``KeyboardInterrupt`` (the pool's signal rule)."""
    from mjbench.runner import RunInterrupted

    try:
        result = run_logged(scenario, log_path, progress=progress, progress_label=label, progress_line=line)
    except RunInterrupted:
        raise KeyboardInterrupt from None
    if folder is not None:
        from mjbench.io.report import write_run

        write_run(Path(folder), result, figures=False)
    return result


FIGURE_JOBS = 2  # processes drawing a run's figures (at most the CPUs)


def figure_jobs() -> int:
    """How many processes draw one run's figures: FIGURE_JOBS, at most the CPUs this process may use."""
    import os

    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    return max(1, min(FIGURE_JOBS, cpus))


def preload_figures():
    """A thread importing matplotlib for the figures (it runs while the stepping thread is in
    MuJoCo, without the GIL); join it before the figures fork."""
    import threading

    def load():
        from mjbench.io.figures import _pyplot

        _pyplot()

    thread = threading.Thread(target=load, name="mjbench figures import", daemon=True)
    thread.start()
    return thread


def compare_logged(scenario, out_dir, *, jobs: int = 2, progress: bool | None = None, arms=None,
                   write: bool = False, figures: bool = True) -> dict:
    """The arms of :func:`mjbench.runner.compare` (default: adaptation off and on), each
    logging to OUT/ARM/run.mcap. ``write``: also the comparison folder of ``mjbench compare``
    (:func:`mjbench.io.report.write_comparison`): each arm's run folder, written by the
    worker that ran it, OUT/comparison.json, and with ``figures`` every figure (each arm's set
    and the side-by-side one), drawn after the arms by this process and one forked from it
    (matplotlib is imported here while the arms run). Returns the results by arm label, in order.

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
                pool.submit(name, _run_arm, arm, str(logs[name]), show, name, line % jobs,
                            str(out / name) if write else None)
            preload = preload_figures() if write and figures else None  # while the arms run
            try:
                for done in pool.results(ordered=True):
                    results[done.key] = done.result()
            finally:
                if preload is not None:
                    preload.join()
        if write:  # comparison.json last: a folder with it is complete (an interrupted one has none)
            from mjbench.io.report import write_comparison

            if figures:
                _comparison_figures(out, results)
            write_comparison(out, results, figures=False, arms_written=True)
    except KeyboardInterrupt:
        raise KeyboardInterrupt(_discard_unfinished(out, logs, results)) from None
    return results


def _comparison_figures(out: Path, results: dict) -> list[Path]:
    """Every figure of a comparison folder: each arm's set (OUT/ARM/figures) and the side-by-side
    one with rms_bars.png (OUT/figures), drawn in :func:`figure_jobs` processes."""
    from mjbench.io.figures import draw_figures
    from mjbench.io.report import comparison_figure_tasks, figure_events, run_figure_tasks

    work = []
    for name, result in results.items():
        work += run_figure_tasks(out / name / "figures", {"run": result.series}, result.scenario,
                                 {"run": figure_events(result.metrics)})
    return draw_figures(work + comparison_figure_tasks(out, results), figure_jobs())


def _discard_unfinished(out: Path, logs: dict, finished: dict) -> str:
    """Remove the logs of the arms that had not finished and the temporary files of writes cut
    short (:func:`mjbench.io.atomic.write_text_atomic` names them ``.NAME.*.tmp``); say what is kept."""
    for name, log in logs.items():
        if name not in finished:
            log.unlink(missing_ok=True)
    for name in logs:
        folder = out / name
        if folder.is_dir():
            for pattern in (".*.tmp", ".*.tmp.png", ".*.tmp.npz"):
                for temporary in folder.rglob(pattern):
                    temporary.unlink(missing_ok=True)
            if name not in finished and not any(folder.iterdir()):
                folder.rmdir()
    kept = [f"{name} finished (log {logs[name]})" for name in logs if name in finished]
    dropped = [name for name in logs if name not in finished]
    return "; ".join(kept + ([f"{', '.join(dropped)} did not finish and left no files"] if dropped else []))


__all__ = ["run_logged", "compare_logged", "preload_figures", "figure_jobs", "LOG_NAME"]
