"""Runs that write their MCAP log as they go: one scenario, or the two arms of a comparison.

The comparison arms run in worker processes; each worker builds its own :class:`McapSink`
(sinks hold open files and cannot be pickled), so only the scenario and the log path cross
the process boundary. Stopping: Ctrl-C reaches every process of the terminal's group; a
SIGTERM to the parent is passed on to the workers. Either way every arm's ``finish`` closes
its log and the parent raises :class:`~mjbench.runner.RunInterrupted` naming where each
arm stopped.
"""

from __future__ import annotations

import os
import signal
import sys
from pathlib import Path

LOG_NAME = "run.mcap"

_running = False


def run_logged(scenario, log_path, *, progress: bool | None = None, progress_label: str | None = None,
               progress_line: int = 0):
    """``run_scenario`` with an :class:`McapSink` writing ``log_path``."""
    from mjbench.io.mcap_log import McapSink
    from mjbench.runner import run_scenario

    return run_scenario(scenario, progress=progress, sinks=(McapSink(log_path),),
                        progress_label=progress_label, progress_line=progress_line)


def _worker_sigterm(signum, frame):
    if _running:
        raise KeyboardInterrupt  # the runner turns it into RunInterrupted and the sink closes the log
    os._exit(0)  # an idle worker just leaves


def _worker_init() -> None:
    signal.signal(signal.SIGTERM, _worker_sigterm)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent passes Ctrl-C on as SIGTERM


def _run_arm(scenario, log_path: str, progress: bool = False, label: str | None = None, line: int = 0):
    """("completed", RunResult) or ("interrupted", RunStatus): RunInterrupted itself does not
    survive pickling (its constructor takes a RunStatus, pickle passes the message)."""
    from mjbench.runner import RunInterrupted

    global _running
    _running = True
    try:
        result = run_logged(scenario, log_path, progress=progress, progress_label=label, progress_line=line)
    except RunInterrupted as error:
        return "interrupted", error.status
    finally:
        _running = False
    return "completed", result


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
    the comparison are drawn at the same time."""
    from concurrent.futures import ProcessPoolExecutor

    from mjbench.runner import RunInterrupted, RunStatus, check_design, comparison_arms

    arms = comparison_arms(scenario, arms)
    for arm in arms.values():
        check_design(arm)  # refuse before starting any process
    out = Path(out_dir)
    logs = {name: out / name / LOG_NAME for name in arms}
    if jobs <= 1:
        results = {}
        for name, arm in arms.items():
            results[name] = run_logged(arm, logs[name], progress=progress)
            if write_arms:
                _write_arm(str(out / name), results[name])
        if while_writing is not None:
            while_writing(results)
        return results
    results, stopped = {}, {}
    show = sys.stderr.isatty() if progress is None else progress  # one bar per arm, each on its own line

    def collect(name, outcome):
        state, value = outcome
        if state == "completed":
            results[name] = value
        else:
            stopped[name] = value

    with ProcessPoolExecutor(max_workers=min(jobs, len(arms)), initializer=_worker_init) as pool:
        futures = {name: pool.submit(_run_arm, arm, str(logs[name]), show, name, line % jobs)
                   for line, (name, arm) in enumerate(arms.items())}
        try:
            for name, future in futures.items():
                collect(name, future.result())
        except KeyboardInterrupt:
            for process in list(getattr(pool, "_processes", {}).values()):
                try:
                    os.kill(process.pid, signal.SIGTERM)
                except (ProcessLookupError, OSError):
                    pass
            for name, future in futures.items():
                if name in results or name in stopped:
                    continue
                try:
                    collect(name, future.result(timeout=60))
                except BaseException as error:  # noqa: BLE001 - report every arm, whatever stopped it
                    stopped[name] = RunStatus("interrupted", float("nan"), f"{type(error).__name__}: {error}")
            if not stopped:
                raise
        if not stopped and (write_arms or while_writing is not None):
            writes = [pool.submit(_write_arm, str(out / name), result) for name, result in results.items()] if write_arms else []
            if while_writing is not None:
                while_writing(results)
            for future in writes:
                future.result()
    if stopped:
        where = "; ".join(f"{name} at t = {status.time_s:.3f} s (log {logs[name]})" for name, status in stopped.items())
        first = min(stopped.values(), key=lambda s: s.time_s if s.time_s == s.time_s else float("inf"))
        raise RunInterrupted(RunStatus("interrupted", first.time_s, f"interrupted: {where}"))
    return results


__all__ = ["run_logged", "compare_logged", "LOG_NAME"]
