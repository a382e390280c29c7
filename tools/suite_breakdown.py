"""A suite's score per law and scenario, with intervals: where each method wins.

    python tools/suite_breakdown.py suites/thesis_tuned runs/suites/thesis_tuned [--split test] [--out FILE.md]

Reads DIR/runs.jsonl (what ``mjbench suite`` wrote) and, for every arm and every scenario entry
of the split (the variants of an entry pooled: ``plants`` is its 4 drawn plants x the seeds),
prints the leaderboard's own score (:func:`mjbench.suite.objective.run_score`: the mean over
agents of RMS(y - y0) / the baseline's on the same scenario and seed, a failed run 10) as
mean [95 % bootstrap interval] (the leaderboard's interval, :func:`bootstrap_interval`) and the
failed runs, as a markdown table with the best arm of each column in bold (fewest failures
first, then the score, as the leaderboard ranks).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from mjbench.suite.leaderboard import bootstrap_interval, run_summary
from mjbench.suite.objective import run_failed, run_score
from mjbench.suite.plan import load_suite_plan


def breakdown(suite: str, folder: str, split: str = "test") -> tuple[list[str], dict]:
    """(entry names, {arm: {entry: (scores, failed)}}) from the folder's records."""
    plan = load_suite_plan(suite, split=split)
    records = {}
    for line in (Path(folder) / "runs.jsonl").read_text().splitlines():
        if line.strip():
            record = json.loads(line)
            records[record["run_id"]] = record
    entries = [e.name for e in plan.suite.scenarios if split == "all" or e.split == split]
    by_key = {(r.scenario_name, r.arm, r.seed): records.get(r.run_id) for r in plan.runs}
    table = {}
    for run in plan.runs:
        record = by_key[(run.scenario_name, run.arm, run.seed)]
        if record is None:
            raise SystemExit(f"{folder}: run {run.run_id} has no record; finish the suite first")
        summary = run_summary(record, by_key.get((run.scenario_name, plan.suite.baseline, run.seed)))
        entry = next(name for name in sorted(entries, key=len, reverse=True)
                     if run.scenario_name == name or run.scenario_name.startswith((name + ".", name + "_")))
        scores, failed = table.setdefault(run.arm, {}).setdefault(entry, ([], [0]))
        scores.append(run_score(summary))
        failed[0] += int(run_failed(summary))
    return entries, table


def markdown(entries: list[str], table: dict) -> str:
    best = {}
    for entry in entries:
        best[entry] = min(table, key=lambda arm: (table[arm][entry][1][0],
                                                  sum(table[arm][entry][0]) / len(table[arm][entry][0])))
    lines = ["| law | " + " | ".join(entries) + " |", "|---|" + "---|" * len(entries)]
    for arm in table:
        cells = []
        for entry in entries:
            scores, failed = table[arm][entry]
            interval = bootstrap_interval(scores)
            low, high = interval["ci95"] or (interval["mean"], interval["mean"])
            text = f"{interval['mean']:.3f} [{low:.2f}, {high:.2f}]"
            if failed[0]:
                text += f" {failed[0]}/{len(scores)} failed"
            cells.append(f"**{text}**" if best[entry] == arm else text)
        lines.append(f"| {arm} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("suite")
    parser.add_argument("folder")
    parser.add_argument("--split", default="test", choices=("test", "train", "all"))
    parser.add_argument("--out")
    args = parser.parse_args(argv)
    text = markdown(*breakdown(args.suite, args.folder, args.split))
    if args.out:
        Path(args.out).write_text(text)
    sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
