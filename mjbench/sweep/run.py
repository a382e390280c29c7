"""The one resumable-run loop (sweeps, suites, the tuning study's baseline), and a sweep on it.

:func:`run_recorded` runs a fixed list of runs into a folder's run store
(:mod:`mjbench.sweep.store`): read what is recorded, skip the runs whose record is final
(:func:`~mjbench.sweep.store.runs_to_skip`; ``lost`` runs, and with ``retry_failed`` failed
ones, run again), run at most ``limit`` of the pending ones through the pool
(:func:`mjbench.sweep.executors.run_tasks`), append each outcome as it finishes, show a
progress bar and a line per run, and write the tables at the end, also after an interruption
(from the store on disk, which is the truth). Ctrl-C or SIGTERM (the pool's signal rule,
:mod:`mjbench.workers`): the runs in flight are not recorded, the tables cover what is, and
``KeyboardInterrupt`` goes on up with one line saying how much is recorded. Rerunning resumes.
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

from mjbench.io.atomic import write_text_atomic
from mjbench.sweep.executors import RunTask, run_tasks
from mjbench.sweep.plan import SweepPlan
from mjbench.sweep.store import RunStore, runs_to_skip, write_tables
from mjbench.sweep.summary import write_summary


@dataclass(frozen=True)
class SweepResult:
    """What one invocation of :func:`run_recorded` did (a sweep's, a suite's).

    Attributes:
        records: the latest record of every run of the plan that is recorded, by run id.
        ran: run ids run by this invocation, in the order they finished.
        skipped: run ids skipped because they were already recorded.
        remaining: runs of the plan still without a final record (``--limit``, lost runs).
        written: the table and summary files written.
    """

    records: dict
    ran: tuple[str, ...]
    skipped: tuple[str, ...]
    remaining: int
    written: tuple[Path, ...]

    @property
    def problems(self) -> int:
        """Recorded runs that failed (an exception) or were lost (a worker died)."""
        return sum(r.get("status") in ("failed", "lost") for r in self.records.values())


def pending_runs(runs: Sequence, records: dict, *, retry_failed: bool = False) -> list:
    """The runs (a plan's ``runs``, or a plan) without a final record, in order."""
    skip = runs_to_skip(records, retry_failed=retry_failed)
    return [run for run in getattr(runs, "runs", runs) if run.run_id not in skip]


def run_recorded(runs: Sequence, out: str | Path, *, name: str, store: RunStore | None = None,
                 files: dict[str, str] | None = None, tables: Callable[[dict], list[Path]] | None = None,
                 executor: str = "local", jobs: int = 2, address: str | None = None, limit: int | None = None,
                 retry_failed: bool = False, batch: bool = False, progress: bool | None = None,
                 log: Callable[[str], None] | None = None, run_lines: bool = True,
                 run_line: Callable[[int, int, object, dict], str] | None = None) -> SweepResult:
    """Run the runs not yet recorded in ``out/runs.jsonl`` (module docstring).

    Args:
        runs: objects with ``run_id``, ``scenario`` and ``describe()`` (the record's fields), in order.
        name: what the lines call it (``sweep friction``).
        store: an open store to append to (the caller closes it); default: ``out``'s, opened here.
        files: ``{file name: text}`` written atomically into ``out`` before the runs (the plan).
        tables: ``tables(records)`` writes the tables and returns their paths (after the runs,
            also after an interruption); records are by run id, the runs' only.
        limit: run at most that many of the pending runs.
        retry_failed: also run again the runs recorded ``failed``.
        batch: step together what can share a ``mujoco.batch`` (local executor).
        progress: a tqdm bar on stderr (default: when stderr is a terminal).
        log: gets one line per finished run (unless ``run_lines`` is false; ``run_line(k, n, run,
            record)`` writes it, default ``[k/n] run ID STATUS (wall s): error``) and a closing
            line (default: print to stdout).

    Raises:
        KeyboardInterrupt: Ctrl-C or SIGTERM, with a message saying how much is recorded.
    """
    out = Path(out)
    log = log or (lambda line: print(line, flush=True))
    run_line = run_line or _run_line
    own_store = store is None
    store = store or RunStore(out)
    in_plan = {run.run_id: run for run in runs}
    records = {k: v for k, v in store.read().items() if k in in_plan}
    for warning in store.warnings:
        print(f"mjbench {name.split()[0]}: warning: {warning}", file=sys.stderr)
    pending = pending_runs(runs, records, retry_failed=retry_failed)
    pending_ids = {run.run_id for run in pending}
    skipped = tuple(run.run_id for run in runs if run.run_id not in pending_ids)
    if limit is not None:
        pending = pending[:limit]
    if own_store:
        store.open()
    for file_name, text in (files or {}).items():
        write_text_atomic(out / file_name, text)
    bar = _progress_bar(len(in_plan), len(skipped), name, progress)
    say = (lambda line: bar.write(line, file=sys.stdout)) if bar is not None else log
    if not run_lines:
        say = lambda line: None  # noqa: E731
    ran: list[str] = []
    start = time.perf_counter()

    def on_result(outcome: dict) -> None:
        run = in_plan[outcome["run_id"]]
        record = {**run.describe(), **outcome, "executor": executor}
        store.append(record)
        ran.append(run.run_id)
        say(run_line(len(ran), len(pending), run, record))
        if bar is not None:
            bar.update(1)

    written: list[Path] = []
    interrupted = False
    try:
        run_tasks([RunTask(run.run_id, run.scenario) for run in pending], on_result,
                  executor=executor, jobs=jobs, address=address, batch=batch)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        if own_store:
            store.close()
        if bar is not None:
            bar.close()
        # the log on disk is the truth: a Ctrl-C held back during the last append lands right
        # after it, before ``ran`` learns of that run, so the tables are built from the log
        records = {k: v for k, v in RunStore(out).read().items() if k in in_plan}
        if records and tables is not None:
            written += tables(records)
    if interrupted:
        recorded = len(in_plan) - len(pending_runs(runs, records))
        raise KeyboardInterrupt(f"{recorded} of {len(in_plan)} runs are recorded in {store.path}; "
                                "run the same command again to resume")
    remaining = len(pending_runs(runs, records, retry_failed=False))
    log(f"{name}: ran {len(ran)} runs in {time.perf_counter() - start:.1f} s, skipped {len(skipped)} "
        f"already recorded; {remaining} of {len(in_plan)} still to run")
    return SweepResult(records, tuple(ran), skipped, remaining, tuple(written))


def run_sweep(plan: SweepPlan, out: str | Path, *, executor: str = "local", jobs: int = 2,
              address: str | None = None, limit: int | None = None, retry_failed: bool = False,
              progress: bool | None = None, log: Callable[[str], None] | None = None,
              run_lines: bool = True, batch: bool = True) -> SweepResult:
    """Run the plan's pending runs (:func:`run_recorded`), appending each to ``out/runs.jsonl``
    as it finishes, then rewrite ``runs.csv`` (+ ``runs.parquet``), ``summary.json`` and
    ``ratio.png``; ``out/plan.json`` and ``out/sweep.yaml`` record the plan."""
    out = Path(out)
    files = {"plan.json": json.dumps(plan.to_dict(), indent=1) + "\n",
             "sweep.yaml": plan.path.read_text(encoding="utf-8")}
    return run_recorded(plan.runs, out, name=f"sweep {plan.name}", files=files,
                        tables=lambda records: write_tables(out, plan, records) + write_summary(out, plan, records),
                        executor=executor, jobs=jobs, address=address, limit=limit, retry_failed=retry_failed,
                        batch=batch, progress=progress, log=log, run_lines=run_lines, run_line=_sweep_run_line)


def _run_line(k: int, n: int, run, record: dict, what: str = "") -> str:
    """``[k/n] run ID STATUS WHAT (wall s): error``."""
    wall = record.get("wall_time_s")
    line = (f"[{k}/{n}] run {run.run_id} {record['status']:<8}" + (f" {what}" if what else "")
            + (f" ({wall:.1f} s)" if isinstance(wall, (int, float)) else ""))
    return line + (f": {record['error']}" if record.get("error") else "")


def _sweep_run_line(k: int, n: int, spec, record: dict) -> str:
    where = ", ".join(f"{a}={v}" for a, v in spec.axes.items())
    return _run_line(k, n, spec, record, f"{spec.arm} seed={spec.seed}" + (f" {where}" if where else ""))


def _progress_bar(total: int, initial: int, name: str, progress: bool | None):
    if progress is None:
        progress = sys.stderr.isatty()
    if not progress:
        return None
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, desc=name, unit="run", file=sys.stderr)
