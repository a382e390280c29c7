"""``mjbench sweep SWEEP.yaml [--executor local|ray] [--address ADDR] [--out DIR]``.

Wire it into the main parser with ``register_sweep_command(subparsers)``. The handler returns
the exit code: 0 = every run of the plan recorded (or the ``--limit`` reached) and none failed,
1 = the sweep went through but some runs failed (an exception) or were lost (a worker died);
their errors are in ``DIR/runs.jsonl``. Bad input raises :class:`mjbench.errors.MjbenchInputError`
(one line, exit 2) before anything is written. Ctrl-C or SIGTERM leaves every finished run
recorded and re-raises ``KeyboardInterrupt`` (one line saying how much is recorded, exit 130);
the same command resumes.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from mjbench.errors import MjbenchInputError

EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130


def add_sweep_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("sweep", help="sweep YAML file, or a built-in name such as sweeps/friction (mjbench scenarios --kind sweep; docs/sweeps.md)")
    parser.add_argument("--executor", default="local", choices=("local", "ray"),
                        help="local: this machine, runs that can share a mujoco.batch stepped together on --jobs "
                             "threads, the rest in --jobs worker processes (default); ray: Ray tasks on a cluster")
    parser.add_argument("--address", help="Ray cluster address (auto, ray://HOST:10001, HOST:6379); default: a local Ray")
    parser.add_argument("--jobs", type=int, default=2,
                        help="local batch threads and worker processes, or the CPUs of a local Ray "
                             "(default 2; 1 = run in this process)")
    parser.add_argument("--no-batch", action="store_true",
                        help="local: every run in its own worker process (no mujoco.batch); same results")
    parser.add_argument("--out", help="results folder (default runs/sweeps/NAME); rerunning resumes it")
    parser.add_argument("--limit", type=int, metavar="N", help="run at most N of the runs not yet recorded")
    parser.add_argument("--dry-run", action="store_true", help="print the plan and what is recorded; run and write nothing")
    parser.add_argument("--retry-failed", action="store_true",
                        help="also rerun runs recorded as failed (an exception); lost runs always rerun")
    parser.add_argument("--quiet", action="store_true", help="no line per finished run (the progress bar stays on a terminal)")
    parser.add_argument("--plugin", dest="plugins", action="append", default=[], metavar="FILE.py",
                        help="import a Python file that defines control laws and register them (repeatable); "
                             "local worker processes load it too (Ray nodes need it installed as a package)")


def register_sweep_command(subparsers) -> argparse.ArgumentParser:
    """Add the ``sweep`` subcommand to an ``argparse`` subparsers object; returns its parser."""
    parser = subparsers.add_parser(
        "sweep",
        help="run a parameter sweep over a base scenario; write runs.jsonl, runs.csv, summary.json, ratio.png",
        description="Expand a sweep file (axes over scenario keys: grid, random or Latin hypercube; repetitions; "
        "adaptation off/on arms) into runs with stable ids, run those not yet recorded in DIR, append each to "
        "DIR/runs.jsonl as it finishes, then write DIR/runs.csv (and runs.parquet with pyarrow), summary.json "
        "and ratio.png. Rerunning the same command resumes.",
    )
    add_sweep_arguments(parser)
    parser.set_defaults(handler=command_sweep)
    return parser


def command_sweep(args: argparse.Namespace) -> int:
    """Handler: validate everything, then run (or print the plan). Returns the exit code."""
    from mjbench.sweep.executors import check_executor
    from mjbench.sweep.plan import load_plan

    check_executor(args.executor, address=args.address, jobs=args.jobs, limit=args.limit)
    if args.plugins:
        from mjbench.laws.registry import load_plugins

        load_plugins(args.plugins)
    plan = load_plan(args.sweep)
    out = Path(args.out or f"runs/sweeps/{plan.name}")
    if out.exists() and not out.is_dir():
        raise MjbenchInputError(f"--out {out}: exists and is not a folder; give a folder for the results")
    if args.dry_run:
        print(format_plan(plan, out))
        return 0

    from mjbench.sweep.run import run_sweep

    sweep = plan.sweep
    print(f"sweep {plan.name}: {len(plan.runs)} runs ({plan.points} points x {len(sweep.seed_list)} repetitions x "
          f"{len(sweep.arms)} arms), {args.executor} executor, {args.jobs} workers; results in {out}", flush=True)
    result = run_sweep(plan, out, executor=args.executor, jobs=args.jobs, address=args.address, limit=args.limit,
                       retry_failed=args.retry_failed, run_lines=not args.quiet, batch=not args.no_batch)
    from mjbench.sweep.summary import format_summary_table
    import json

    summary = json.loads((out / "summary.json").read_text()) if (out / "summary.json").is_file() else None
    if summary is not None:
        print(format_summary_table(summary))
    print(f"wrote {', '.join(str(p) for p in result.written) or 'nothing'}; runs in {out}/runs.jsonl")
    if result.problems:
        print(f"mjbench sweep: {result.problems} runs failed or were lost; their errors are in {out}/runs.jsonl",
              file=sys.stderr)
        return 1
    return 0


def format_plan(plan, out: Path) -> str:
    """The plan as a table, with what ``out`` already records (``--dry-run``)."""
    from mjbench.sweep.store import RunStore, runs_to_skip

    records = RunStore(out).read()
    done = runs_to_skip(records)
    sweep = plan.sweep
    lines = [f"sweep {plan.name} ({plan.path}): {len(plan.runs)} runs = {plan.points} points x "
             f"{len(sweep.seed_list)} repetitions x {len(sweep.arms)} arms ({sweep.method}); "
             f"{len(done & {s.run_id for s in plan.runs})} already recorded in {out}"]
    head = ["index", "run_id", "point", "rep", "seed", "arm"] + list(plan.axis_labels) + ["recorded"]
    rows = [[str(s.index), s.run_id, str(s.point), str(s.repetition), str(s.seed), s.arm]
            + [str(s.axes[a]) for a in plan.axis_labels] + [records.get(s.run_id, {}).get("status", "-")]
            for s in plan.runs]
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(head)]
    lines.append("  ".join(h.ljust(w) for h, w in zip(head, widths)))
    lines += ["  ".join(c.ljust(w) for c, w in zip(row, widths)) for row in rows]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """``python -m mjbench.sweep``: the same handler, with the main CLI's error handling."""
    import signal

    parser = argparse.ArgumentParser(prog="mjbench sweep", description="Run a parameter sweep (see docs/sweeps.md).")
    add_sweep_arguments(parser)
    args = parser.parse_args(argv)
    from mjbench.sim.blas import single_blas_thread_for_this_process

    single_blas_thread_for_this_process()

    def terminate_as_interrupt(signum, frame):
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, terminate_as_interrupt)
    try:
        return command_sweep(args)
    except MjbenchInputError as error:
        print(f"mjbench sweep: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt as error:  # one line: what is recorded (the run loop's message)
        from mjbench.workers import interrupted_line

        print(f"mjbench sweep: {interrupted_line(error)}", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        signal.signal(signal.SIGTERM, previous)
