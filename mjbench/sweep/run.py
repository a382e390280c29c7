"""Run a sweep plan into a results folder, resuming what is already recorded there."""

from __future__ import annotations

import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from mjbench.io.atomic import write_text_atomic
from mjbench.sweep.executors import RunTask, run_tasks
from mjbench.sweep.plan import SweepPlan
from mjbench.sweep.store import RunStore, runs_to_skip, write_tables
from mjbench.sweep.summary import write_summary


@dataclass(frozen=True)
class SweepResult:
    """What one invocation did.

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


def pending_runs(plan: SweepPlan, records: dict, *, retry_failed: bool = False) -> list:
    """The plan's runs without a final record, in plan order."""
    skip = runs_to_skip(records, retry_failed=retry_failed)
    return [spec for spec in plan.runs if spec.run_id not in skip]


def run_sweep(plan: SweepPlan, out: str | Path, *, executor: str = "local", jobs: int = 2,
              address: str | None = None, limit: int | None = None, retry_failed: bool = False,
              progress: bool | None = None, log: Callable[[str], None] | None = None,
              run_lines: bool = True, batch: bool = True) -> SweepResult:
    """Run the plan's pending runs, appending each to ``out/runs.jsonl`` as it finishes, then
    rewrite ``runs.csv`` (+ ``runs.parquet``), ``summary.json`` and ``ratio.png``.

    ``limit`` runs at most that many of the pending runs. ``log`` gets one line per finished
    run (unless ``run_lines`` is false) and a closing line (default: print to stdout);
    ``progress`` shows a tqdm bar on stderr (default: when stderr is a terminal). On Ctrl-C the tables are still written for what is recorded
    and ``KeyboardInterrupt`` propagates.
    """
    out = Path(out)
    log = log or (lambda line: print(line, flush=True))
    store = RunStore(out)
    in_plan = {spec.run_id: spec for spec in plan.runs}
    records = {k: v for k, v in store.read().items() if k in in_plan}
    for warning in store.warnings:
        print(f"mjbench sweep: warning: {warning}", file=sys.stderr)
    pending = pending_runs(plan, records, retry_failed=retry_failed)
    pending_ids = {spec.run_id for spec in pending}
    skipped = tuple(spec.run_id for spec in plan.runs if spec.run_id not in pending_ids)
    if limit is not None:
        pending = pending[:limit]
    store.open()
    write_text_atomic(out / "plan.json", json.dumps(plan.to_dict(), indent=1) + "\n")
    write_text_atomic(out / "sweep.yaml", plan.path.read_text(encoding="utf-8"))
    bar = _progress_bar(len(plan.runs), len(skipped), plan.name, progress)
    say = (lambda line: bar.write(line, file=sys.stdout)) if bar is not None else log
    if not run_lines:
        say = lambda line: None  # noqa: E731
    ran: list[str] = []
    start = time.perf_counter()

    def on_result(outcome: dict) -> None:
        spec = in_plan[outcome["run_id"]]
        record = {**spec.describe(), **outcome, "executor": executor}
        store.append(record)
        records[spec.run_id] = record
        ran.append(spec.run_id)
        say(_run_line(len(ran), len(pending), spec, record))
        if bar is not None:
            bar.update(1)

    written: list[Path] = []
    try:
        run_tasks([RunTask(spec.run_id, spec.scenario) for spec in pending], on_result,
                  executor=executor, jobs=jobs, address=address, batch=batch)
    finally:
        store.close()
        if bar is not None:
            bar.close()
        # the log on disk is the truth: a Ctrl-C held back during the last append lands right
        # after it, before ``records`` learns of that run, so the tables are built from the log
        records = {k: v for k, v in RunStore(out).read().items() if k in in_plan}
        if records:
            written += write_tables(out, plan, records)
            written += write_summary(out, plan, records)
    remaining = len(pending_runs(plan, records, retry_failed=False))
    log(f"sweep {plan.name}: ran {len(ran)} runs in {time.perf_counter() - start:.1f} s, "
        f"skipped {len(skipped)} already recorded; {remaining} of {len(plan.runs)} still to run")
    return SweepResult(records, tuple(ran), skipped, remaining, tuple(written))


def _run_line(k: int, n: int, spec, record: dict) -> str:
    where = ", ".join(f"{a}={v}" for a, v in spec.axes.items())
    wall = record.get("wall_time_s")
    line = (f"[{k}/{n}] run {spec.run_id} {record['status']:<8} {spec.arm} seed={spec.seed}"
            + (f" {where}" if where else "") + (f" ({wall:.1f} s)" if isinstance(wall, (int, float)) else ""))
    if record.get("error"):
        line += f": {record['error']}"
    return line


def _progress_bar(total: int, initial: int, name: str, progress: bool | None):
    if progress is None:
        progress = sys.stderr.isatty()
    if not progress:
        return None
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, desc=f"sweep {name}", unit="run", file=sys.stderr)
