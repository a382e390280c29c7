"""The ``mjbench`` command line.

Every subcommand turns bad input into one clear message on stderr and exit code 2,
with no traceback and nothing written.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
from pathlib import Path

from mjbench.errors import MjbenchInputError

EXIT_BAD_INPUT = 2
EXIT_STOPPED_ON_FAILURE = 3  # the scenario's safety.on_failure: stop ended the run early

_whole_process = False  # main() runs as the ``mjbench`` process itself (argv from the command line)


def _import_mujoco_without_gl() -> None:
    """Import MuJoCo with ``MUJOCO_GL=disable`` when this process is the ``mjbench`` command.

    MuJoCo's default GL context (GLFW) costs about 0.15 s of start-up (the ``glfw`` package
    checks its library's version in a child Python), and mjbench never renders with it:
    clips use egl or osmesa (:mod:`mjbench.io.video`), in a subprocess once ``mujoco`` is
    loaded. ``MUJOCO_GL`` is set for the import only and removed again, so worker processes
    and anything started later see the environment as it was. Nothing is done when the user
    set ``MUJOCO_GL``, when ``mujoco`` is already loaded, or when :func:`main` was called with
    an argument list (from Python: the caller may render with MuJoCo's default GL later).
    """
    if not _whole_process or "mujoco" in sys.modules or "MUJOCO_GL" in os.environ:
        return
    os.environ["MUJOCO_GL"] = "disable"
    try:
        import mujoco  # noqa: F401
    except Exception:  # the command imports it again and reports the problem as it always did
        pass
    finally:
        os.environ.pop("MUJOCO_GL", None)


def _add_scenario_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", help="scenario YAML file, or a built-in scenario's name such as paper ('mjbench scenarios' lists them)")
    parser.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY.PATH=VALUE",
        help="override a scenario key; the value is parsed as YAML, never evaluated (repeatable)",
    )


def _add_plugin_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--plugin",
        dest="plugins",
        action="append",
        default=[],
        metavar="FILE.py",
        help="import a Python file that defines control laws (mjbench.laws.Law subclasses) and register them (repeatable)",
    )


def _load_plugins(args: argparse.Namespace) -> None:
    if getattr(args, "plugins", None):
        from mjbench.laws.registry import load_plugins

        load_plugins(args.plugins)


def command_laws(args: argparse.Namespace) -> int:
    """List the registered control laws, one line each; with --tunables each law's tunable
    settings (``Law.tunables``) below it, one per line, with the default of its __init__."""
    from mjbench.laws.arms import BUILTIN_ARMS
    from mjbench.laws.registry import available_laws, law_source, law_tunables

    _load_plugins(args)
    laws = available_laws()
    width = max(len(n) for n in list(laws) + list(BUILTIN_ARMS))
    # every declaration checked before anything is printed: a bad one is one LawError line (exit 2)
    tunables = {name: law_tunables(cls) for name, cls in laws.items()} if args.tunables else {}
    indent = " " * (width + 2)
    for name, cls in laws.items():
        where = law_source(name)
        tag = "" if where == "built-in" else f"  [{where}]"
        if getattr(cls, "kind", "") == "learned":  # a trained policy (mjbench train), not a designed law
            tag = "  [learned]" + tag
        summary = cls.summary or ((cls.__doc__ or "").strip().splitlines() or [""])[0]
        print(f"{name:<{width}}  {summary}{tag}")
        if args.tunables:
            for tunable, default in tunables[name].values():
                print(f"{indent}{tunable.describe()} (default {default!r})")
            if not tunables[name]:
                print(f"{indent}(no tunables)")
    print(f"{'adaptive_off':<{width}}  (compare arm) thesis with the adaptive part off")
    print(f"{'adaptive_on':<{width}}  (compare arm) thesis with the adaptive part on as the scenario says")
    return 0


def command_scenarios(args: argparse.Namespace) -> int:
    """List the built-in scenarios, sweeps and suites; with NAME, print that file's path and text."""
    from mjbench.resources import builtin_scenarios, resolve_input_path, scenarios_dir

    if args.name:
        path = resolve_input_path(args.name)
        if args.resolved:
            from mjbench.scenario import load_scenario
            from mjbench.io.report import scenario_yaml

            print(f"# {args.name}: {path} with its base: chain merged, every default written out")
            print(scenario_yaml(load_scenario(path)), end="")
            return 0
        print(f"# {path}")
        print(path.read_text(encoding="utf-8"), end="")
        return 0
    found = builtin_scenarios()
    if args.kind:
        kind = {"network": "network scenario", "tuned": "tuned settings"}.get(args.kind, args.kind)
        found = [b for b in found if b.kind == kind]
    if not found:
        print(f"no built-in of kind {args.kind} in {scenarios_dir()}")
        return 0
    width = max(len(b.name) for b in found)
    kinds = max(len(b.kind) for b in found)
    columns = shutil.get_terminal_size((120, 20)).columns
    print(f"built-in scenarios in {scenarios_dir()}; run one by name (mjbench run paper), "
          "print one with mjbench scenarios NAME, copy it to edit")
    for b in found:
        room = max(20, columns - width - kinds - 4)
        text = b.description if len(b.description) <= room else b.description[: room - 3].rstrip() + "..."
        print(f"{b.name:<{width}}  {b.kind:<{kinds}}  {text}")
    return 0


def command_model(args: argparse.Namespace) -> int:
    """Write the MJCF of the plant a scenario describes and print its summary."""
    _import_mujoco_without_gl()
    from mjbench.platform.builder import build_plant
    from mjbench.platform.summary import plant_summary
    from mjbench.scenario.parts import resolve
    from mjbench.scenario import load_scenario
    from mjbench.io.atomic import write_text_atomic

    scenario = load_scenario(args.scenario, args.overrides)
    if args.nominal:
        scenario = scenario.nominal()
    out = Path(args.out)
    if out.exists() and out.is_dir():
        raise MjbenchInputError(f"--out {out}: is a folder; give a file name such as {out / 'plant.xml'}")
    parts = resolve(scenario)
    plant = build_plant(parts.plant)
    write_text_atomic(out, plant.to_xml())
    print(plant_summary(parts.plant, parts.sensors, parts.control_period_s, plant))
    print(f"wrote {out}")
    return 0


def _load(args: argparse.Namespace):
    from mjbench.scenario import load_scenario

    _load_plugins(args)
    scenario = load_scenario(args.scenario, args.overrides)
    from mjbench.laws.registry import get_law

    get_law(scenario.controller.law)  # an unknown law is refused before anything is written
    return scenario


def _prepare_out_dir(out: Path) -> Path:
    if out.exists() and not out.is_dir():
        raise MjbenchInputError(f"--out {out}: exists and is not a folder; give a folder for the results")
    _check_writable(out, "--out")
    return out


OUTPUT_OPTIONS = ("out", "simulate")  # the options that name something a command writes


def _check_outputs(args: argparse.Namespace) -> None:
    """Before any work: every output the command line names (``--out``, ``--simulate``) must be
    writable (a command's default output folder is checked where it is chosen)."""
    for option in OUTPUT_OPTIONS:
        value = getattr(args, option, None)
        if isinstance(value, (str, Path)) and str(value):
            _check_writable(Path(value), f"--{option}")


def _check_writable(path: Path, option: str) -> None:
    from mjbench.io.atomic import unwritable_reason

    reason = unwritable_reason(path)
    if reason is not None:
        raise MjbenchInputError(f"cannot write {path} ({option}): {reason}; choose another {option}")


def command_design(args: argparse.Namespace) -> int:
    """Print the design checks of a scenario (A_fi Hurwitz, gamma_i, rho(FA), (2.15), Assumptions 4-7)."""
    from mjbench.control.network_setup import design_report
    from mjbench.scenario.parts import resolve
    from mjbench.io.report import format_design_report

    scenario = _load(args)
    parts = resolve(scenario)
    report = design_report(parts.graph, parts.plant, parts.gains)
    print(format_design_report(report.to_dict()))
    if args.out:
        import json
        from mjbench.io.atomic import write_text_atomic

        write_text_atomic(Path(args.out), json.dumps(report.to_dict(), indent=2) + "\n")
        print(f"wrote {args.out}")
    return 0 if not report.violations() else 1


def command_run(args: argparse.Namespace) -> int:
    """Run one scenario headless; write metrics.json, design.json, timeseries.npz, scenario.yaml,
    the log run.mcap (as the run goes) and figures/; with --video also clip.mp4."""
    _import_mujoco_without_gl()
    from mjbench.io.logged import LOG_NAME, figure_jobs, preload_figures, run_logged
    from mjbench.runner import RunInterrupted

    scenario = _load(args)
    out = _prepare_out_dir(Path(args.out or f"runs/{scenario.name}"))
    size = _video_size(args) if args.video else None
    log = out / LOG_NAME
    preload = []  # matplotlib loads while the run steps (from the end of its first chunk)
    try:
        result = run_logged(scenario, log, progress=None, while_stepping=lambda: preload.append(preload_figures()))
    except RunInterrupted as error:
        print(
            f"mjbench run: the log up to t = {error.status.time_s:.3f} s is in {log} (read it with: mjbench replay {log})",
            file=sys.stderr,
        )
        raise
    finally:
        for thread in preload:
            thread.join()
    from mjbench.io.report import format_metrics_table, write_run  # after the run: nothing in it before the first step

    figures = write_run(out, result, figure_jobs=figure_jobs())
    print(format_metrics_table({"run": result.metrics}))
    ended = getattr(result, "ended", None) or {}
    _print_events(result.metrics.get("events", []))
    if ended.get("state") not in (None, "completed"):
        print(f"run {ended['state']} at t = {ended['time_s']:.3f} s: {ended.get('reason', '')}")
    print(
        f"{result.steps} steps in {result.wall_time_s:.1f} s; wrote {out}/metrics.json, timeseries.npz, design.json, "
        f"{LOG_NAME} and {len(figures)} figures in {out}/figures"
    )
    if args.video:
        from mjbench.io.video import default_window, render_clip

        start, end = default_window(scenario, float(result.series.time_s[-1]))
        info = render_clip(log, out / "clip.mp4", start=start, end=end, fps=args.fps, size=size)
        print(_clip_line(info))
    return EXIT_STOPPED_ON_FAILURE if ended.get("state") == "stopped" else 0


def _print_events(events: list) -> None:
    """One line per kind of event: how many, the first time and who."""
    if not events:
        return
    kinds: dict[str, list] = {}
    for event in events:
        kinds.setdefault(event["kind"], []).append(event)
    parts = []
    for kind, items in kinds.items():
        first = items[0]
        who = f" {first['agent']}" if first.get("agent") else ""
        parts.append(f"{kind} x{len(items)} (first at {first['time_s']:.2f} s{who})")
    print("events: " + "; ".join(parts))


def command_compare(args: argparse.Namespace) -> int:
    """Run adaptation off and on from one scenario; print the table; write comparison.json,
    one run folder per arm (each with its run.mcap and figures), figures/ side by side and
    report.html (mjbench.io.html_report)."""
    from mjbench.io.logged import compare_logged

    scenario = _load(args)
    out = _prepare_out_dir(Path(args.out or f"runs/{scenario.name}"))
    _import_mujoco_without_gl()
    from mjbench.runner import comparison_arms

    arms = comparison_arms(scenario, args.arms)  # bad arms are refused before anything is written
    what = "adaptation off and on" if args.arms is None else ", ".join(arms)
    print(f"running {scenario.name!r}: {scenario.duration:g} s, {what} ({args.jobs} processes) ...", flush=True)
    from mjbench.io.report import format_metrics_table

    results = compare_logged(scenario, out, jobs=args.jobs, progress=None, arms=args.arms, write=True)
    print(format_metrics_table({arm: r.metrics for arm, r in results.items()}))
    print(f"wrote {out}/comparison.json, {out}/figures/ (with rms_bars.png) and one folder per arm (run.mcap, figures/)")
    if not args.no_report:
        from mjbench.io.report_cli import write_report_and_say

        print(write_report_and_say(out))
    return 0


def command_replay(args: argparse.Namespace) -> int:
    """Rebuild metrics, time series and figures from a run log alone."""
    import json

    from mjbench.io.atomic import write_text_atomic
    from mjbench.io.replay import read_log
    from mjbench.io.report import format_metrics_table, logged_filter_episodes

    log = read_log(args.log)
    out = Path(args.out) if args.out else log.path.parent / "replay"
    _prepare_out_dir(out)
    print(f"{log.path}: {log.metadata.get('scenario_name', '?')}, seed {log.metadata.get('seed')}, "
          f"MuJoCo {log.metadata.get('mujoco_version')}, mjbench {log.metadata.get('mjbench_version')}")
    print(f"run {log.ended()}; {log.series.time_s.size} records, {len(log.events)} events")
    if not log.series.time_s.size:
        raise MjbenchInputError(f"{log.path}: the log holds no record yet; nothing to rebuild")
    metrics = log.metrics()
    metrics["events"] = [e for e in log.events if e.get("kind") != "run_end"]
    metrics["ended"] = log.end if log.end is not None else {"state": "killed", "time_s": log.last_time_s, "reason": "log not finalized"}
    from mjbench.io.report import metrics_with_fields

    metrics = metrics_with_fields({**metrics, "law": {"name": log.series.law}}, log.series)
    out.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out / "metrics.json", json.dumps(metrics, indent=2, default=float) + "\n")
    write_text_atomic(out / "events.json", json.dumps(log.events, indent=2) + "\n")
    write_text_atomic(out / "plant.xml", log.mjcf)
    write_text_atomic(out / "scenario.yaml", log.scenario_yaml)
    temporary = out / ".timeseries.npz.tmp.npz"
    log.series.save(temporary)
    temporary.replace(out / "timeseries.npz")
    from mjbench.io.figures import write_figures

    try:
        voltage_limit = log.scenario().platform.motor.voltage_limit_v
    except Exception:  # a log from another mjbench version: the figures do not need the scenario
        voltage_limit = 10.0
    figures = write_figures({"run": log.series}, out / "figures", title=log.metadata.get("scenario_name", "run"),
                            w_max=log.w_max(), voltage_limit_v=voltage_limit,
                            events={"run": metrics["events"] + logged_filter_episodes(log.agent_signals)})
    print(format_metrics_table({"replay": metrics}))
    print(f"wrote {out}/metrics.json, events.json, timeseries.npz, scenario.yaml, plant.xml and {len(figures)} figures in {out}/figures")
    return 0


def _video_size(args: argparse.Namespace) -> tuple[int, int]:
    from mjbench.io.video import parse_size

    return parse_size(args.size)


def _clip_line(info) -> str:
    return (
        f"wrote {info.path}: {info.frames} frames, t = {info.start_s:g} .. {info.end_s:g} s at {info.fps} fps, "
        f"{info.size[0]}x{info.size[1]}, MUJOCO_GL={info.backend}, {info.ms_per_frame:.0f} ms per frame"
    )


def command_render(args: argparse.Namespace) -> int:
    """Render an MP4 clip off-screen from a run log's states (no re-simulation)."""
    from mjbench.io.video import render_clip

    size = _video_size(args)
    source = Path(args.source)
    folder = source if source.is_dir() else source.parent
    out = Path(args.out) if args.out else folder / "clip.mp4"
    info = render_clip(source, out, start=args.start, end=args.end, fps=args.fps, size=size)
    print(_clip_line(info))
    return 0


def _add_video_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--fps", type=int, default=30, help="frames per second of the clip (default 30)")
    parser.add_argument("--size", default="640x480", metavar="WxH", help="frame size, even numbers (default 640x480)")


class _VersionAction(argparse.Action):
    """``--version``: reads the installed versions only when asked (the metadata lookup costs
    ~35 ms, too much for every start of the command)."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS, help=None):
        super().__init__(option_strings, dest=dest, default=default, nargs=0,
                         help=help or "print mjbench's, MuJoCo's and Python's versions and exit")

    def __call__(self, parser, namespace, values, option_string=None):
        print(_versions())  # on stdout, as argparse's own version action
        parser.exit()


def _versions() -> str:
    """``mjbench X (MuJoCo Y, Python Z)``, read from the installed metadata (no import of mujoco)."""
    from importlib.metadata import PackageNotFoundError, version

    from mjbench import __version__

    try:
        mujoco_version = version("mujoco")
    except PackageNotFoundError:
        mujoco_version = "not installed"
    return f"mjbench {__version__} (MuJoCo {mujoco_version}, Python {sys.version.split()[0]})"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="mjbench",
        description="MuJoCo testbed for distributed adaptive control of multiagent systems (three-cart IP02 platform).",
    )
    parser.add_argument("--version", action=_VersionAction)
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
    run.add_argument("--video", action="store_true", help="also render DIR/clip.mp4 (10 s from just before the leader's first step)")
    _add_video_arguments(run)
    _add_plugin_argument(run)
    run.set_defaults(handler=command_run)

    comp = sub.add_parser("compare", help="run adaptation off and on (or any laws: --arms); write comparison.json")
    _add_scenario_arguments(comp)
    comp.add_argument("--out", help="output folder (default runs/NAME)")
    comp.add_argument("--jobs", type=int, default=2, help="processes to run the arms in (default 2)")
    comp.add_argument("--arms", help="comma-separated arms: law names with optional settings, NAME[:key=value...] "
                      "(default adaptive_off,adaptive_on; 'mjbench laws' lists the laws)")
    comp.add_argument("--no-report", action="store_true", help="do not write DIR/report.html (mjbench report)")
    _add_plugin_argument(comp)
    comp.set_defaults(handler=command_compare)

    replay = sub.add_parser("replay", help="rebuild metrics and figures from a run log (run.mcap) alone")
    replay.add_argument("log", help="a run.mcap, or the run folder holding it")
    replay.add_argument("--out", help="output folder (default: LOG's folder/replay)")
    replay.set_defaults(handler=command_replay)

    render = sub.add_parser("render", help="render an MP4 clip off-screen from a run log's states")
    render.add_argument("source", metavar="RUN_DIR_OR_LOG", help="a run folder or its run.mcap")
    render.add_argument("--start", type=float, help="clip start, simulation time in s (default: the log's start)")
    render.add_argument("--end", type=float, help="clip end in s (default: start + 10 s, or the log's end)")
    render.add_argument("--out", help="output .mp4 (default RUN_DIR/clip.mp4)")
    _add_video_arguments(render)
    render.set_defaults(handler=command_render)
    scenarios = sub.add_parser("scenarios", help="list the built-in scenarios, sweeps and suites (run any by name)")
    scenarios.add_argument("name", nargs="?", help="print this built-in's path and YAML (e.g. paper, adverse/link_cut)")
    scenarios.add_argument("--kind", choices=["scenario", "network", "sweep", "suite", "tuned"], help="list only this kind")
    scenarios.add_argument("--resolved", action="store_true",
                           help="with NAME (a platform scenario): print it merged with its base: chain and every default, a file that stands alone")
    scenarios.set_defaults(handler=command_scenarios)
    laws = sub.add_parser("laws", help="list the registered control laws, one line each")
    _add_plugin_argument(laws)
    laws.add_argument("--tunables", action="store_true",
                      help="also list each law's tunable settings (range, scale, default) below it (docs/laws.md)")
    laws.set_defaults(handler=command_laws)
    from mjbench.io.foxglove_layout import register_layout_command

    register_layout_command(sub)
    from mjbench.suite.cli import register_suite_command

    register_suite_command(sub, _add_plugin_argument)
    from mjbench.tune.cli import register_tune_command

    register_tune_command(sub, _add_plugin_argument)
    from mjbench.learn.cli import register_train_command

    register_train_command(sub)
    from mjbench.network.cli import register_network_command

    register_network_command(sub)
    from mjbench.sweep.cli import register_sweep_command

    register_sweep_command(sub)
    from mjbench.calibrate.cli import register_calibrate_commands

    register_calibrate_commands(sub)
    from mjbench.bench_cli import register_bench_command  # the parser only: mjbench.bench loads when it runs

    register_bench_command(sub)
    from mjbench.io.report_cli import register_report_command

    register_report_command(sub)
    return parser




def _terminate_as_interrupt(signum, frame):  # SIGTERM ends a run like Ctrl-C: sinks close their files
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    import signal

    global _whole_process
    parser = build_parser()
    args = parser.parse_args(argv)
    _whole_process = argv is None
    from mjbench.sim.blas import single_blas_thread_for_this_process

    single_blas_thread_for_this_process()
    previous = signal.signal(signal.SIGTERM, _terminate_as_interrupt)
    try:
        _check_outputs(args)
        return args.handler(args)
    except MjbenchInputError as error:
        print(f"mjbench {args.command}: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt as error:  # one line; the message says what was kept (mjbench.workers)
        from mjbench.workers import interrupted_line

        print(f"mjbench {args.command}: {interrupted_line(error)}", file=sys.stderr)
        return 130
    except BrokenPipeError:  # mjbench scenarios | head: the reader left; say nothing more
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except Exception as error:  # a run that stopped early says where; anything else is a bug and shows its traceback
        from mjbench.runner import RunInterrupted

        from mjbench.io.video import RenderUnavailable

        if isinstance(error, RunInterrupted):
            print(f"mjbench {args.command}: {error}", file=sys.stderr)
            return 130
        if isinstance(error, RenderUnavailable):
            print(f"mjbench {args.command}: error: {error}", file=sys.stderr)
            return 1
        raise
    finally:
        signal.signal(signal.SIGTERM, previous)
        _whole_process = False


def entry() -> None:
    """The ``mjbench`` console command: :func:`main`, then a quick exit. Once the command has
    returned, its files are closed and its output written; what is left is the interpreter's
    teardown of every imported module (matplotlib, scipy, MuJoCo: about 0.2 s here), which no
    output depends on. So the atexit functions run (multiprocessing's, logging's, temporary
    folders' cleanup), the standard streams are flushed, and the process ends with the exit code.
    A traceback (a bug) leaves the normal way."""
    import atexit

    code = main()
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    except BrokenPipeError:  # the reader left: nothing more to say
        pass
    atexit._run_exitfuncs()
    os._exit(int(code or 0))


if __name__ == "__main__":
    entry()
