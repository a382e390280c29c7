"""``mjbench suite SUITE.yaml``: every law of a suite over every scenario, with seeds; a leaderboard."""

from __future__ import annotations

import argparse
from pathlib import Path

from mjbench.errors import MjbenchInputError


def register_suite_command(subparsers, add_plugin_argument) -> argparse.ArgumentParser:
    parser = subparsers.add_parser(
        "suite",
        help="run every law of a suite over every scenario with seeds; write leaderboard.json/.csv/.md/.png and report.html",
        description="Expand a suite file (scenarios x laws x seeds), run the runs not yet recorded in DIR "
        "(local worker processes or Ray; DIR/runs.jsonl, resumable; --limit N runs at most N), then write DIR/leaderboard.json, "
        "leaderboard.csv, leaderboard.md, leaderboard.png and report.html, the sortable page (docs/laws.md, docs/report.md).",
    )
    parser.add_argument("suite", help="suite YAML file, or a built-in name such as suites/thesis (mjbench scenarios --kind suite)")
    parser.add_argument("--executor", default="local", choices=("local", "ray"))
    parser.add_argument("--address", help="Ray cluster address; default: a local Ray")
    parser.add_argument("--jobs", type=int, default=2, help="worker processes or local Ray CPUs (default 2)")
    parser.add_argument("--out", help="results folder (default runs/suites/NAME); rerunning resumes it")
    parser.add_argument("--split", default="test", choices=("train", "test", "all"),
                        help="which scenarios to run: the held-out test split (default), the train split that "
                        "mjbench tune tunes on, or all (a suite without splits is all test)")
    parser.add_argument("--limit", type=int, metavar="N", help="run at most N of the runs not yet recorded "
                        "(the leaderboard covers what is recorded; rerun to go on)")
    parser.add_argument("--retry-failed", action="store_true",
                        help="also rerun runs recorded as failed (an exception); lost runs always rerun")
    parser.add_argument("--dry-run", action="store_true", help="print the runs and write nothing")
    parser.add_argument("--no-report", action="store_true", help="do not write DIR/report.html (mjbench report)")
    add_plugin_argument(parser)
    parser.set_defaults(handler=command_suite)
    return parser


def command_suite(args: argparse.Namespace) -> int:
    from mjbench.sweep.executors import check_executor
    from mjbench.suite.plan import load_suite_plan

    check_executor(args.executor, address=args.address, jobs=args.jobs, limit=args.limit)
    if args.plugins:
        from mjbench.laws.registry import load_plugins

        load_plugins(args.plugins)
    plan = load_suite_plan(args.suite, split=args.split)
    out = Path(args.out or f"runs/suites/{plan.name}")
    if out.exists() and not out.is_dir():
        raise MjbenchInputError(f"--out {out}: exists and is not a folder; give a folder for the results")
    scenarios = len(plan.scenario_names)
    print(f"suite {plan.name}, {plan.split} split: {len(plan.runs)} runs ({scenarios} scenarios x {len(plan.arms)} laws, "
          f"seeds {plan.seeds} where they matter)")
    if args.dry_run:
        for run in plan.runs:
            print(f"  {run.run_id}")
        return 0
    from mjbench.suite.leaderboard import build_leaderboard, leaderboard_markdown
    from mjbench.suite.run import run_suite

    result = run_suite(plan, out, executor=args.executor, jobs=args.jobs, address=args.address, limit=args.limit,
                       retry_failed=args.retry_failed)
    print(leaderboard_markdown(build_leaderboard(plan, result.records)))
    print(f"wrote {out}/leaderboard.json, leaderboard.csv, leaderboard.md, leaderboard.png and runs.jsonl")
    if not args.no_report:
        from mjbench.io.report_cli import write_report_and_say

        print(write_report_and_say(out))
    return 0
