"""``mjbench tune SUITE --law NAME``: tune one law's declared settings on a suite's train split."""

from __future__ import annotations

import argparse
from pathlib import Path

from mjbench.errors import MjbenchInputError


def register_tune_command(subparsers, add_plugin_argument) -> argparse.ArgumentParser:
    parser = subparsers.add_parser(
        "tune",
        help="tune one law's declared settings on a suite's train split (Optuna); write DIR/tuned.yaml",
        description="Search the law's declared tunables (mjbench laws --tunables) with a seeded Optuna TPE "
        "sampler on the suite's train split, every trial scored by the one objective of the leaderboard; the study "
        "is DIR/study.db (rerun with a larger --trials to go on). Writes DIR/tuned.yaml (use it in a suite as "
        "NAME@PATH), DIR/trials.csv, DIR/history.png and DIR/report.html (docs/laws.md, 'Tuning').",
    )
    parser.add_argument("suite", help="suite YAML file, or a built-in name such as suites/thesis")
    parser.add_argument("--law", required=True, help="the law or arm to tune: NAME (adaptive_on for the thesis law "
                        "with adaptation on), or NAME:key=value to fix settings that are then not tuned")
    parser.add_argument("--trials", type=int, default=40, help="finished trials the study should hold (default 40)")
    parser.add_argument("--split", default="train", choices=("train", "test", "all"),
                        help="the scenarios to tune on (default train; tuning on test defeats the held-out report)")
    parser.add_argument("--out", help="the study folder (default runs/tune/SUITE/LAW); rerunning resumes it")
    parser.add_argument("--executor", default="local", choices=("local", "ray"))
    parser.add_argument("--address", help="Ray cluster address; default: a local Ray")
    parser.add_argument("--jobs", type=int, default=2, help="runs at once: worker processes or Ray CPUs (default 2)")
    parser.add_argument("--seed", type=int, default=0, help="the sampler's seed (default 0)")
    parser.add_argument("--batch", type=int, default=None,
                        help="trials asked together (default 4); the trials tried depend on it and --seed, not on --jobs")
    add_plugin_argument(parser)
    parser.set_defaults(handler=command_tune)
    return parser


def command_tune(args: argparse.Namespace) -> int:
    from mjbench.sweep.executors import check_executor
    from mjbench.tune.study import DEFAULT_BATCH

    check_executor(args.executor, address=args.address, jobs=args.jobs)
    if args.trials < 1:
        raise MjbenchInputError(f"--trials {args.trials}: give the number of finished trials the study should hold (1 or more)")
    batch = DEFAULT_BATCH if args.batch is None else args.batch
    if not 1 <= batch <= 256:
        raise MjbenchInputError(f"--batch {batch}: give the trials asked together, 1 to 256")
    if not 0 <= args.seed < 2**31:
        raise MjbenchInputError(f"--seed {args.seed}: give a seed from 0 to 2**31 - 1")
    try:
        import optuna  # noqa: F401
    except ImportError:
        raise MjbenchInputError("mjbench tune needs Optuna: pip install 'mjbench[tune]' (or pip install optuna)") from None
    if args.plugins:
        from mjbench.laws.registry import load_plugins

        load_plugins(args.plugins)
    from mjbench.tune.study import prepare, tune

    setup = prepare(args.suite, args.law, split=args.split)
    out = Path(args.out or f"runs/tune/{setup.suite_name}/{setup.arm.label}")
    if out.exists() and not out.is_dir():
        raise MjbenchInputError(f"--out {out}: exists and is not a folder; give a folder for the study")
    print(f"tune {setup.arm.label} on suite {setup.suite_name}, {setup.split} split: {len(setup.runs)} runs per trial, "
          f"{len(setup.distributions)} settings ({', '.join(setup.distributions)}), {args.trials} trials, seed {args.seed}, "
          f"batch {batch}", flush=True)
    tune(setup, out, trials=args.trials, seed=args.seed, batch=batch, executor=args.executor, jobs=args.jobs,
         address=args.address)
    print(f"wrote {out}/tuned.yaml, trials.csv, history.png and study.db")
    return 0
