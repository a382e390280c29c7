"""Run a suite: its pending runs through the one resumable-run loop
(:func:`mjbench.sweep.run.run_recorded`: DIR/runs.jsonl appended as runs finish, rerunning
resumes, lost runs run again, ``limit``, a progress bar), then the leaderboard
(:mod:`mjbench.suite.leaderboard`), also after an interruption."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Callable

from mjbench.sweep.run import SweepResult, run_recorded
from mjbench.suite.leaderboard import write_leaderboard


def run_suite(plan, out: str | Path, *, executor: str = "local", jobs: int = 2, address: str | None = None,
              limit: int | None = None, retry_failed: bool = False, progress: bool | None = None,
              log: Callable[[str], None] | None = None) -> SweepResult:
    """Run what is not yet recorded (at most ``limit`` runs), then write the leaderboard of what is.

    Raises:
        KeyboardInterrupt: Ctrl-C or SIGTERM (the leaderboard is written for what is recorded).
    """
    out = Path(out)
    files = {"suite.yaml": plan.path.read_text(encoding="utf-8"),
             "plan.json": json.dumps({"suite": plan.name, "runs": [{"run_id": r.run_id, **r.describe()}
                                                                    for r in plan.runs]}, indent=1) + "\n"}
    return run_recorded(plan.runs, out, name=f"suite {plan.name}", files=files,
                        tables=lambda records: write_leaderboard(out, plan, records), executor=executor, jobs=jobs,
                        address=address, limit=limit, retry_failed=retry_failed, progress=progress, log=log)
