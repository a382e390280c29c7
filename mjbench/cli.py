"""The ``mjbench`` command line.

Every subcommand turns bad input into one clear message on stderr and exit code 2,
with no traceback and nothing written.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from mjbench.errors import MjbenchInputError

EXIT_BAD_INPUT = 2


def _add_scenario_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", help="scenario YAML file (see scenarios/)")
    parser.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY.PATH=VALUE",
        help="override a scenario key; the value is parsed as YAML, never evaluated (repeatable)",
    )


def command_model(args: argparse.Namespace) -> int:
    """Write the MJCF of the plant a scenario describes and print its summary."""
    from mjbench.platform.builder import build_plant
    from mjbench.platform.summary import plant_summary
    from mjbench.scenario import load_scenario
    from mjbench.io.atomic import write_text_atomic

    scenario = load_scenario(args.scenario, args.overrides)
    if args.nominal:
        scenario = scenario.nominal()
    out = Path(args.out)
    if out.exists() and out.is_dir():
        raise MjbenchInputError(f"--out {out}: is a folder; give a file name such as {out / 'plant.xml'}")
    plant = build_plant(scenario)
    write_text_atomic(out, plant.to_xml())
    print(plant_summary(scenario, plant))
    print(f"wrote {out}")
    return 0


def _load(args: argparse.Namespace):
    from mjbench.scenario import load_scenario

    return load_scenario(args.scenario, args.overrides)


def _prepare_out_dir(out: Path) -> Path:
    if out.exists() and not out.is_dir():
        raise MjbenchInputError(f"--out {out}: exists and is not a folder; give a folder for the results")
    return out


def command_design(args: argparse.Namespace) -> int:
    """Print the design checks of a scenario (A_fi Hurwitz, gamma_i, rho(FA), (2.15), Assumptions 4-7)."""
    from mjbench.control.from_scenario import design_report
    from mjbench.sim.report import format_design_report

    scenario = _load(args)
    report = design_report(scenario)
    print(format_design_report(report.to_dict()))
    if args.out:
        import json
        from mjbench.io.atomic import write_text_atomic

        write_text_atomic(Path(args.out), json.dumps(report.to_dict(), indent=2) + "\n")
        print(f"wrote {args.out}")
    return 0 if not report.violations() else 1


def command_run(args: argparse.Namespace) -> int:
    """Run one scenario headless and write metrics.json, design.json, timeseries.npz, scenario.yaml."""
    from mjbench.sim.report import format_metrics_table, write_run
    from mjbench.sim.runner import run_scenario

    scenario = _load(args)
    out = _prepare_out_dir(Path(args.out or f"runs/{scenario.name}"))
    result = run_scenario(scenario, progress=None)
    write_run(out, result)
    print(format_metrics_table({"run": result.metrics}))
    print(f"{result.steps} steps in {result.wall_time_s:.1f} s; wrote {out}/metrics.json, timeseries.npz, design.json")
    return 0


def command_compare(args: argparse.Namespace) -> int:
    """Run adaptation off and on from one scenario; print the table; write comparison.json."""
    from mjbench.sim.report import format_metrics_table, write_comparison
    from mjbench.sim.runner import compare

    scenario = _load(args)
    out = _prepare_out_dir(Path(args.out or f"runs/{scenario.name}"))
    print(f"running {scenario.name!r}: {scenario.duration:g} s, adaptation off and on ({args.jobs} processes) ...", flush=True)
    results = compare(scenario, jobs=args.jobs, progress=None)
    write_comparison(out, results)
    print(format_metrics_table({arm: r.metrics for arm, r in results.items()}))
    print(f"wrote {out}/comparison.json and one folder per arm")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="mjbench",
        description="MuJoCo testbed for distributed adaptive control of multiagent systems (three-cart IP02 platform).",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    model = sub.add_parser("model", help="write the compiled MJCF of a scenario's plant and print its summary")
    _add_scenario_arguments(model)
    model.add_argument("--out", required=True, help="output MJCF file (.xml)")
    model.add_argument(
        "--nominal", action="store_true", help="switch every unmodeled effect off (friction, cable, sensor effects)"
    )
    model.set_defaults(handler=command_model)

    design = sub.add_parser("design", help="print the design checks of a scenario's controllers")
    _add_scenario_arguments(design)
    design.add_argument("--out", help="also write the report as JSON to this file")
    design.set_defaults(handler=command_design)

    run = sub.add_parser("run", help="run a scenario headless; write metrics.json and the time series")
    _add_scenario_arguments(run)
    run.add_argument("--out", help="output folder (default runs/NAME)")
    run.set_defaults(handler=command_run)

    comp = sub.add_parser("compare", help="run adaptation off and on; write comparison.json")
    _add_scenario_arguments(comp)
    comp.add_argument("--out", help="output folder (default runs/NAME)")
    comp.add_argument("--jobs", type=int, default=2, help="processes to run the two arms in (default 2)")
    comp.set_defaults(handler=command_compare)
    return parser




def _terminate_as_interrupt(signum, frame):  # SIGTERM ends a run like Ctrl-C: sinks close their files
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    import signal

    parser = build_parser()
    args = parser.parse_args(argv)
    previous = signal.signal(signal.SIGTERM, _terminate_as_interrupt)
    try:
        return args.handler(args)
    except MjbenchInputError as error:
        print(f"mjbench {args.command}: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print(f"mjbench {args.command}: interrupted", file=sys.stderr)
        return 130
    except Exception as error:  # a run that stopped early says where; anything else is a bug and shows its traceback
        from mjbench.sim.runner import RunInterrupted

        if isinstance(error, RunInterrupted):
            print(f"mjbench {args.command}: {error}", file=sys.stderr)
            return 130
        raise
    finally:
        signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
