"""``mjbench train SUITE --out DIR``: CMA-ES over the learned law's residual weights on a suite's train split."""

from __future__ import annotations

import argparse
from pathlib import Path

from mjbench.errors import MjbenchInputError


def register_train_command(subparsers) -> argparse.ArgumentParser:
    from mjbench.learn.defaults import (DEFAULT_GENERATIONS, DEFAULT_HIDDEN, DEFAULT_POPULATION, DEFAULT_SIGMA0,
                                        DEFAULT_U_MAX_V)

    parser = subparsers.add_parser(
        "train",
        help="train the learned law's residual policy with CMA-ES on a suite's train split; write DIR/policy.npz",
        description="CMA-ES (the cma package: pip install 'mjbench[train]') over the weights of the learned law's "
        "residual networks (mjbench/laws/learned.py), from all zeros (the consensus law), every candidate scored by "
        "the leaderboard's objective on the suite's train split with the compiled kernel. Writes DIR/policy.npz "
        "(the best candidate; use it with --set controller.law_settings={weights: DIR/policy.npz}), "
        "DIR/learning_curve.png, DIR/train.csv, DIR/candidates.npz and DIR/train.yaml; rerun the same command to "
        "resume (docs/learning.md, 'A learned policy').",
    )
    parser.add_argument("suite", help="suite YAML file, or a built-in name such as suites/thesis")
    parser.add_argument("--out", help="the training folder (default runs/train/SUITE); rerunning resumes it")
    parser.add_argument("--generations", type=int, default=DEFAULT_GENERATIONS,
                        help=f"CMA-ES generations (default {DEFAULT_GENERATIONS})")
    parser.add_argument("--population", type=int, default=DEFAULT_POPULATION,
                        help=f"candidates per generation (default {DEFAULT_POPULATION})")
    parser.add_argument("--seed", type=int, default=0, help="CMA-ES's seed (default 0; cma gets seed + 1)")
    parser.add_argument("--jobs", type=int, default=2, help="runs at once, worker processes (default 2); the result "
                        "does not depend on it")
    parser.add_argument("--split", default="train", choices=("train", "test", "all"),
                        help="the scenarios to train on (default train; training on test defeats the held-out report)")
    parser.add_argument("--hidden", type=int, default=DEFAULT_HIDDEN, help=f"hidden units (default {DEFAULT_HIDDEN})")
    parser.add_argument("--sigma0", type=float, default=DEFAULT_SIGMA0,
                        help=f"CMA-ES's initial step size on the weights (default {DEFAULT_SIGMA0:g})")
    parser.add_argument("--u-max", dest="u_max", type=float, default=DEFAULT_U_MAX_V,
                        help=f"the residual's bound u_max (V, default {DEFAULT_U_MAX_V:g})")
    parser.set_defaults(handler=command_train)
    return parser


def command_train(args: argparse.Namespace) -> int:
    from mjbench.learn.train import TrainConfig, prepare, require_cma, train

    require_cma()  # one line, exit 2, before anything is read or written
    config = TrainConfig(generations=args.generations, population=args.population, seed=args.seed,
                         sigma0=args.sigma0, hidden=args.hidden, u_max_v=args.u_max, jobs=args.jobs)
    config.check()
    setup = prepare(args.suite, split=args.split)
    out = Path(args.out or f"runs/train/{setup.suite_name}")
    if out.exists() and not out.is_dir():
        raise MjbenchInputError(f"--out {out}: exists and is not a folder; give a folder for the training")
    print(f"train learned on suite {setup.suite_name}, {setup.split} split: {len(setup.runs)} runs per candidate, "
          f"{config.generations} generations x {config.population} candidates, seed {config.seed}, jobs {config.jobs}",
          flush=True)
    train(setup, out, config)
    print(f"wrote {out}/policy.npz, learning_curve.png, train.csv, candidates.npz and train.yaml")
    return 0
