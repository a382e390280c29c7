"""The ``mjbench bench`` parser, without the benchmark: building it imports only argparse.

:mod:`mjbench.bench` (the measurements) imports MuJoCo and numpy at its top; the main CLI
registers this parser instead and imports :mod:`mjbench.bench` only when the command runs,
so that ``mjbench --help`` and every other command start fast. The options are the same as
:func:`mjbench.bench.register_bench_command` (tests/test_startup.py compares the two).
"""

from __future__ import annotations

import argparse

# the first paragraph of mjbench/bench.py's docstring (the parser's description there)
DESCRIPTION = "``mjbench bench``: what a physics step costs, with and without the controller."


def _int_list(text: str) -> tuple[int, ...]:
    if text.strip().lower() in ("", "none"):
        return ()
    try:
        values = tuple(int(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated whole numbers, got {text!r}") from None
    if any(v < 1 for v in values):
        raise argparse.ArgumentTypeError(f"every number must be >= 1, got {text!r}")
    return values


def _positive(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


class _Given(argparse.Action):
    def __call__(self, parser, namespace, values, option_string=None):
        setattr(namespace, self.dest, values)
        setattr(namespace, self.dest + "_given", True)


def command_bench(args: argparse.Namespace) -> int:
    """Handler: imports the benchmark (MuJoCo, numpy) now, then runs it."""
    from mjbench.bench import command_bench as run

    return run(args)


def register_bench_command(subparsers) -> argparse.ArgumentParser:
    """Add ``mjbench bench`` to the CLI's subparsers."""
    parser = subparsers.add_parser(
        "bench",
        help="measure the cost per physics step: raw, reference and fast controller, batch, scaling",
        description=DESCRIPTION,
    )
    parser.add_argument("scenario", nargs="?", default="paper", help="scenario YAML file or built-in name (default paper)")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY.PATH=VALUE",
                        help="override a scenario key (repeatable)")
    parser.add_argument("--out", default="runs/bench/bench.json", help="JSON file to write (default runs/bench/bench.json)")
    parser.add_argument("--plot", help="also write the scaling plot (PNG)")
    parser.add_argument("--steps", type=_positive, default=3000, help="steps per timed single-run measurement (default 3000)")
    parser.add_argument("--reference-steps", type=_positive, default=1000,
                        help="steps per timed run of the slow reference controller (default 1000)")
    parser.add_argument("--repeat", type=_positive, default=15,
                        help="rounds of every measurement; the minimum is reported (default 15)")
    parser.add_argument("--nsim", type=_positive, default=64, help="simulations in the batch measurement (default 64)")
    parser.add_argument("--threads", type=_positive, default=None, help="batch threads (default: all CPUs)")
    parser.add_argument("--carts", type=_int_list, default=(3, 6, 12, 24), action=_Given,
                        help="cart counts for the scaling table (default 3,6,12,24; 'none' to skip)")
    parser.add_argument("--sims", type=_int_list, default=(1, 8, 64, 256), action=_Given,
                        help="batch sizes for the scaling table (default 1,8,64,256; 'none' to skip)")
    parser.add_argument("--scaling-steps", type=_positive, default=2000, help="steps per scaling measurement (default 2000)")
    parser.add_argument("--graph", default="chain", choices=("chain", "ring", "star", "random"),
                        help="graph of the N-cart scenarios (default chain)")
    parser.add_argument("--quick", action="store_true", help="a short run (fewer steps, repeats and sizes)")
    parser.add_argument("--pipeline", action="store_true",
                        help="measure what a user waits for instead: the whole `mjbench run` (log, figures, start-up) "
                             "against raw mujoco.rollout steps (mjbench/pipeline_bench.py)")
    parser.add_argument("--python-law", nargs="?", const="", default=None, metavar="PLUGIN.py",
                        help="measure a suite of 2 scenarios x 4 seeds x 60 s three ways: the compiled consensus law, "
                             "a vectorized Python law in lockstep, the same law alone in worker processes "
                             "(default law: examples/laws/pd_consensus.py; mjbench/pipeline_bench.py)")
    parser.add_argument("--jobs", type=_positive, default=2, help="worker processes for --python-law (default 2)")
    parser.set_defaults(handler=command_bench, carts_given=False, sims_given=False)
    return parser
