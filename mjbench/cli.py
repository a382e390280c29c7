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
    return parser




def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.handler(args)
    except MjbenchInputError as error:
        print(f"mjbench {args.command}: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print(f"mjbench {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
