"""``mjbench calibrate`` and ``mjbench excite`` (docs/calibration.md).

The parsers are built without importing MuJoCo or numpy (``--help`` stays fast); the work is
imported when a command runs.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from mjbench.errors import MjbenchInputError

EXIT_POOR_FIT = 1


def register_calibrate_commands(sub) -> None:
    calibrate = sub.add_parser("calibrate", help="fit the plant's friction and cable parameters to a measured log")
    calibrate.add_argument("log", help="the measured log: a CSV (time_s, NAME.voltage_v, NAME.position_m, "
                           "NAME.angle_rad), an mjbench run.mcap, or a QUARC .mat file (with --column)")
    calibrate.add_argument("--scenario", required=True, help="the scenario whose plant is calibrated (YAML file or built-in name)")
    calibrate.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                           help="override a scenario value before fitting (repeatable)")
    calibrate.add_argument("--fit", nargs="+", metavar="KEY", help="the parameters to fit, as --set paths (default: "
                           "friction, Stribeck speed, damping and cable of every cart in the log)")
    calibrate.add_argument("--out", help="output folder (default runs/calibration)")
    calibrate.add_argument("--column", action="append", default=[], metavar="NAME=VARIABLE:ROW",
                           help="for a .mat log: where each signal is, e.g. agent1.position_m=cart1:1 (repeatable)")
    calibrate.add_argument("--segment", type=float, default=None, metavar="S",
                           help="segment length in s (default 0.2)")
    calibrate.add_argument("--max-segments", type=int, default=60, metavar="N",
                           help="segments per cart, spread over the log (default 60; 0 for all)")
    calibrate.add_argument("--iterations", type=int, default=30, help="least-squares iterations per cart (default 30)")
    calibrate.set_defaults(handler=command_calibrate)

    excite = sub.add_parser("excite", help="write an identification experiment: a setpoint profile for a position loop")
    excite.add_argument("scenario", help="the scenario (its carts and track): YAML file or built-in name")
    excite.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    excite.add_argument("--out", required=True, help="the profile, a CSV: time_s and NAME.setpoint_m per cart")
    excite.add_argument("--simulate", metavar="LOG.csv", help="also run the experiment on the scenario's plant and "
                        "write the log a lab would record (the input of mjbench calibrate)")
    excite.add_argument("--noise", type=float, default=0.0, metavar="M",
                        help="with --simulate: RMS of Gaussian position noise added to the encoder (m)")
    excite.set_defaults(handler=command_excite)


def _output_file(path: str, suffix: str) -> Path:
    out = Path(path)
    if out.is_dir():
        raise MjbenchInputError(f"{out}: is a folder; give a file name such as {out / ('profile' + suffix)}")
    if out.suffix.lower() != suffix:
        raise MjbenchInputError(f"{out}: give a {suffix} file name")
    if not out.parent.exists():
        raise MjbenchInputError(f"{out}: the folder {out.parent} does not exist")
    return out


def _columns(texts: list[str]) -> dict[str, str]:
    columns = {}
    for text in texts:
        name, sep, where = text.partition("=")
        if not sep or not name or not where:
            raise MjbenchInputError(f"--column {text!r}: give NAME=VARIABLE:ROW, e.g. agent1.position_m=cart1:1")
        columns[name.strip()] = where.strip()
    return columns


def command_calibrate(args: argparse.Namespace) -> int:
    from mjbench.calibrate.calibration import calibrate
    from mjbench.calibrate.fit import DEFAULT_SEGMENT_S
    from mjbench.calibrate.measured import read_measured_log
    from mjbench.calibrate.parameters import default_keys, parse_keys
    from mjbench.calibrate.report import write_calibration
    from mjbench.scenario import load_scenario

    out = Path(args.out) if args.out else Path("runs") / "calibration"
    if out.exists() and not out.is_dir():
        raise MjbenchInputError(f"--out {out}: exists and is not a folder; give a folder for the results")
    segment = DEFAULT_SEGMENT_S if args.segment is None else args.segment
    if not 0.005 <= segment <= 10.0:
        raise MjbenchInputError(f"--segment {segment}: give a length between 0.005 and 10 s")
    if args.max_segments < 0 or args.iterations < 1:
        raise MjbenchInputError("--max-segments must be >= 0 and --iterations >= 1")
    scenario = load_scenario(args.scenario, args.overrides)
    log = read_measured_log(args.log, scenario, columns=_columns(args.column))
    keys = parse_keys(args.fit, scenario, log.carts) if args.fit else default_keys(list(log.carts))
    if log.duration_s < segment + 0.05:
        raise MjbenchInputError(f"{args.log}: the log lasts {log.duration_s:.3g} s, shorter than one segment "
                                f"({segment:g} s) and its start window; give a longer log or a shorter --segment")
    for note in log.notes:  # after the arguments are known good: a refused command prints only its error
        print(f"mjbench calibrate: warning: {note}", file=sys.stderr)
    print(f"{log.source}: {log.time_s.size} samples over {log.duration_s:.2f} s, carts {', '.join(log.carts)}; "
          f"fitting {len(keys)} parameters")
    result = calibrate(scenario, log, keys, segment_s=segment, max_segments=args.max_segments or None,
                       max_iterations=args.iterations, progress=lambda line: print(line, flush=True))
    written = write_calibration(result, out)
    print(_table(result))
    for warning in result.warnings:
        print(f"mjbench calibrate: warning: {warning}", file=sys.stderr)
    print(f"wrote {out}/calibration.json, fitted.yaml (over {written[0].parent / (result.scenario.name + '.yaml')}) and "
          f"{sum(1 for p in written if p.suffix == '.png')} figures in {out}/figures")
    return EXIT_POOR_FIT if result.poor else 0


def _table(result) -> str:
    lines = [f"{'parameter':58s} {'initial':>9s} {'fitted':>9s}   95 % interval"]
    for fit in result.fits:
        for i, key in enumerate(fit.keys):
            lo, hi = result.ci95[key]
            note = "" if result.identifiable[key] else "  (only its sum with others is identified)"
            lines.append(f"{key.key:58s} {fit.initial[i]:9.4g} {fit.value[i]:9.4g}   [{lo:.4g}, {hi:.4g}] {key.quantity.unit}{note}")
    for c in result.combinations:
        lines.append(f"{c.cart + '.' + c.name:58s} {c.initial:9.4g} {c.value:9.4g}   [{c.ci95[0]:.4g}, {c.ci95[1]:.4g}]")
    return "\n".join(lines)


def command_excite(args: argparse.Namespace) -> int:
    from mjbench.calibrate.excite import excitation_profile, simulate_profile
    from mjbench.scenario import load_scenario

    out = _output_file(args.out, ".csv")
    log_path = _output_file(args.simulate, ".csv") if args.simulate else None
    if not math.isfinite(args.noise) or args.noise < 0:
        raise MjbenchInputError(f"--noise {args.noise}: give a finite RMS >= 0 (m)")
    scenario = load_scenario(args.scenario, args.overrides)
    profile = excitation_profile(scenario)
    if log_path is not None:
        print(f"simulating the {profile.time_s[-1]:.0f} s experiment on {scenario.name}'s plant (pendulums hanging)", flush=True)
        log = simulate_profile(scenario, profile, noise_position_m=args.noise, seed=scenario.seed)
    profile.to_csv(out)
    print(f"wrote {out}: {profile.time_s.size} setpoints over {profile.time_s[-1]:.1f} s for carts "
          f"{', '.join(profile.setpoint_m)} (a position loop follows them; pendulums hanging)")
    if log_path is not None:
        log.to_csv(log_path)
        print(f"wrote {log_path}: {log.time_s.size} samples (voltage, encoder positions and angles)")
    return 0


__all__ = ["register_calibrate_commands"]
