"""Run a suite: its pending runs on the sweep executors, appended to DIR/runs.jsonl as they
finish (rerunning resumes), then the leaderboard (:mod:`mjbench.suite.leaderboard`)."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path
from typing import Callable

from mjbench.io.atomic import write_text_atomic
from mjbench.sweep.executors import RunTask, run_tasks
from mjbench.sweep.store import RunStore, runs_to_skip
from mjbench.suite.leaderboard import write_leaderboard


def run_suite(plan, out: str | Path, *, executor: str = "local", jobs: int = 2, address: str | None = None,
              log: Callable[[str], None] | None = None) -> dict:
    """Run what is not yet recorded, then write the leaderboard; returns the records by run id."""
    out = Path(out)
    log = log or (lambda line: print(line, flush=True))
    store = RunStore(out)
    in_plan = {run.run_id: run for run in plan.runs}
    records = {k: v for k, v in store.read().items() if k in in_plan}
    for warning in store.warnings:
        print(f"mjbench suite: warning: {warning}", file=sys.stderr)
    skip = runs_to_skip(records)
    pending = [run for run in plan.runs if run.run_id not in skip]
    store.open()
    write_text_atomic(out / "suite.yaml", plan.path.read_text(encoding="utf-8"))
    write_text_atomic(out / "plan.json", json.dumps(
        {"suite": plan.name, "runs": [{"run_id": r.run_id, **r.describe()} for r in plan.runs]}, indent=1) + "\n")
    done = []
    start = time.perf_counter()

    def on_result(outcome: dict) -> None:
        run = in_plan[outcome["run_id"]]
        record = {**run.describe(), **outcome, "executor": executor}
        store.append(record)
        records[run.run_id] = record
        done.append(run.run_id)
        wall = outcome.get("wall_time_s")
        log(f"[{len(done)}/{len(pending)}] {run.run_id} {outcome['status']}"
            + (f" ({wall:.1f} s)" if isinstance(wall, (int, float)) else "")
            + (f": {outcome['error']}" if outcome.get("error") else ""))

    try:
        run_tasks([RunTask(run.run_id, run.scenario) for run in pending], on_result, executor=executor, jobs=jobs,
                  address=address, batch=False)
    finally:
        store.close()
        records = {k: v for k, v in RunStore(out).read().items() if k in in_plan}
        if records:
            write_leaderboard(out, plan, records)
    log(f"suite {plan.name}: ran {len(done)} runs in {time.perf_counter() - start:.1f} s, "
        f"{len(plan.runs) - len(pending)} already recorded")
    return records
