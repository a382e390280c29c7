"""A Foxglove layout for a run log (``run.mcap``): the panels a person opens first.

``mjbench layout RUN_DIR_OR_LOG --out layout.json`` writes it; in Foxglove, open the log,
then *Layouts* -> *Import from file...* and pick the JSON. The layout is built from the log's
own channels and message schemas, so it fits any scenario (any number of agents, any law):

* one **Plot** per agent: ``/run.agents.NAME.y_m`` (the output y_i, m), ``.y_ref_m`` (the
  reference y_ri the law tracks) and ``/run.leader.y0_m`` (the leader's output), with
  simulation time on the x axis (``log_time`` is simulation time); a log of schema version 2
  or older has ``/agents/NAME.y_m`` and ``/leader.y0_m`` instead, and gets those paths;
* a **Plot** of ``w_hat_norm`` (||What_i||, V) of every agent whose law logs it, with the
  projection bound ``w_max`` dashed;
* a **Plot** of the applied voltages ``u_v`` (V) and one of the pendulum angles ``theta_rad``;
* behind the safety filter (docs/safety.md), a **Plot** of each agent's law voltage
  ``u_commanded_v`` and the filtered one ``u_filtered_v`` (V): where they part, the filter acted;
* a **3D** panel showing ``/scene`` (``foxglove.SceneUpdate``: rail, stops, carts, rods,
  the leader's targets) in the ``world`` frame;
* a **Log** panel on ``/log`` (``foxglove.Log``: the events) and **Raw Messages** on
  ``/events``.

The format is the one Foxglove's *Export to file* writes and *Import from file* reads:
``configById`` (panel id ``Type!name`` -> its settings), ``layout`` (a binary tree of
``first`` / ``second`` / ``direction`` / ``splitPercentage``; the leaves are panel ids),
``globalVariables``, ``userNodes`` and ``playbackConfig``. It was not opened in a Foxglove app
here (none runs on these machines); tests/test_foxglove_layout.py checks that every series
path names a field that the log's schema has, and that the tree and the panel settings agree.
"""

from __future__ import annotations

import json
import struct
from pathlib import Path

from mjbench.errors import MjbenchInputError


def log_fields(path: str | Path) -> dict[str, set[str]]:
    """Every channel of an MCAP log: topic -> the top-level field names of its ros2msg schema
    (empty for JSON channels). Reads the summary only (fast for any log length)."""
    from mcap.exceptions import McapError
    from mcap.reader import make_reader

    path = Path(path)
    try:
        with open(path, "rb") as stream:
            summary = make_reader(stream).get_summary()
    except (OSError, McapError, ValueError, struct.error):
        summary = None
    if summary is not None and summary.channels:
        channels, schemas = summary.channels, summary.schemas
    else:  # no summary (a killed writer): the schemas and channels at the head of the data section
        channels, schemas = _head_channels(path)
    if not channels:
        raise MjbenchInputError(f"{path}: cannot read it as an MCAP log (no channels found)")
    from mjbench.io.cdr import schema_paths

    fields: dict[str, set[str]] = {}
    for channel in channels.values():
        schema = schemas.get(channel.schema_id)
        names: set[str] = set()
        if schema is not None and schema.encoding == "ros2msg":
            try:
                names = schema_paths(schema.data.decode("utf-8"))
            except ValueError:  # a type mjbench does not write: no field the layout could plot
                names = set()
        fields[channel.topic] = names
    return fields


def _head_channels(path: Path) -> tuple[dict, dict]:
    """({id: Channel}, {id: Schema}) read with MCAP's streaming reader up to the first chunk (the
    run log registers every channel before it), so a log whose writer was killed works too."""
    from mcap.exceptions import McapError
    from mcap.records import Channel, Chunk, Message, Schema
    from mcap.stream_reader import StreamReader

    channels, schemas = {}, {}
    try:
        with open(path, "rb") as stream:
            for record in StreamReader(stream, skip_magic=False).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, (Chunk, Message)):
                    break
    except (OSError, McapError, ValueError, EOFError, struct.error) as error:
        raise MjbenchInputError(f"{path}: cannot read it as an MCAP log ({str(error) or type(error).__name__})") from None
    return channels, schemas


def _agent_paths(fields: dict[str, set[str]]) -> tuple[dict[str, tuple[str, set[str]]], str | None]:
    """({agent: (the path its fields follow, its field names)}, the leader's y0 path or None):
    from ``/run`` (schema version 3: ``/run.agents.NAME.y_m``) or, in older logs, the
    ``/agents/NAME`` channels and ``/leader``."""
    if "/run" in fields:
        run = fields["/run"]
        agents = sorted({path.split(".")[1] for path in run if path.startswith("agents.") and path.count(".") >= 2})
        paths = {}
        for name in agents:
            prefix = f"agents.{name}."
            paths[name] = (f"/run.{prefix}", {path[len(prefix):] for path in run if path.startswith(prefix)})
        return paths, ("/run.leader.y0_m" if "leader.y0_m" in run else None)
    agents = sorted(topic[len("/agents/"):] for topic in fields if topic.startswith("/agents/"))
    leader = "/leader.y0_m" if "/leader" in fields and "y0_m" in fields["/leader"] else None
    return {name: (f"/agents/{name}.", fields[f"/agents/{name}"]) for name in agents}, leader


def _series(path: str, label: str, **style) -> dict:
    return {"value": path, "enabled": True, "timestampMethod": "receiveTime", "label": label, **style}


def _plot(title: str, series: list[dict]) -> dict:
    return {"paths": series, "foxglovePanelTitle": title, "showLegend": True, "legendDisplay": "floating",
            "showXAxisLabels": True, "showYAxisLabels": True, "isSynced": True, "xAxisVal": "timestamp",
            "sidebarDimension": 240}


def _split(items: list, direction: str) -> dict | str:
    """A mosaic tree splitting ``items`` (panel ids or trees) evenly along ``direction``."""
    if len(items) == 1:
        return items[0]
    return {"first": items[0], "second": _split(items[1:], direction), "direction": direction,
            "splitPercentage": 100.0 / len(items)}


def run_layout(fields: dict[str, set[str]]) -> dict:
    """The layout (module docstring) for a log with these channels (:func:`log_fields`)."""
    paths, leader = _agent_paths(fields)
    agents = sorted(paths)
    if not agents:
        raise MjbenchInputError("the log has neither a /run channel with agents nor /agents/NAME channels; "
                                "is it an mjbench run log?")
    config: dict[str, dict] = {}

    def path(name: str, field: str) -> str:
        return paths[name][0] + field

    def has(name: str, field: str) -> bool:
        return field in paths[name][1]

    agent_panels = []
    for name in agents:
        series = [_series(path(name, "y_m"), "y")]
        if has(name, "y_ref_m"):
            series.append(_series(path(name, "y_ref_m"), "y_r", lineStyle="dashed"))
        if leader:
            series.append(_series(leader, "y0", lineStyle="dotted"))
        panel = f"Plot!{name}"
        config[panel] = _plot(f"{name}: y, y_r, y0 (m)", series)
        agent_panels.append(panel)
    weights = [name for name in agents if has(name, "w_hat_norm")]
    summary_panels = []
    if weights:
        series = [_series(path(name, "w_hat_norm"), f"{name} ||W||") for name in weights]
        series += [_series(path(name, "w_max"), f"{name} W_max", lineStyle="dashed") for name in weights
                   if has(name, "w_max")]
        config["Plot!weights"] = _plot("||W_hat|| (V)", series)
        summary_panels.append("Plot!weights")
    config["Plot!voltages"] = _plot("applied voltage u (V)", [_series(path(n, "u_v"), n) for n in agents])
    config["Plot!angles"] = _plot("pendulum angle (rad)", [_series(path(n, "theta_rad"), n) for n in agents
                                                            if has(n, "theta_rad")])
    summary_panels += ["Plot!voltages", "Plot!angles"]
    filtered = [n for n in agents if has(n, "u_filtered_v")]
    if filtered:
        series = []
        for n in filtered:
            series += [_series(path(n, "u_commanded_v"), f"{n} law", lineStyle="dashed"),
                       _series(path(n, "u_filtered_v"), f"{n} filtered")]
        config["Plot!safety_filter"] = _plot("safety filter: the law's voltage and the filtered one (V)", series)
        summary_panels.append("Plot!safety_filter")
    side = []
    if "/scene" in fields:
        config["3D!scene"] = {"foxglovePanelTitle": "the carts (/scene)", "followTf": "world",
                              "topics": {"/scene": {"visible": True}}, "layers": {}, "transforms": {}, "scene": {},
                              "cameraState": {"distance": 1.6, "perspective": True, "phi": 70, "thetaOffset": 0,
                                              "target": [0, 0, 0.15], "targetOffset": [0, 0, 0],
                                              "targetOrientation": [0, 0, 0, 1], "fovy": 45, "near": 0.01, "far": 100}}
        side.append("3D!scene")
    if "/log" in fields:
        config["RosOut!events"] = {"foxglovePanelTitle": "events (/log)", "topicToRender": "/log",
                                   "searchTerms": [], "minLogLevel": 1}
        side.append("RosOut!events")
    if "/events" in fields:
        config["RawMessages!events"] = {"foxglovePanelTitle": "events (/events)", "topicPath": "/events",
                                        "diffEnabled": False, "diffMethod": "custom", "diffTopicPath": "",
                                        "showFullMessageForDiff": False}
        side.append("RawMessages!events")
    left = {"first": _split(agent_panels, "column"), "second": _split(summary_panels, "column"),
            "direction": "row", "splitPercentage": 50.0}
    tree = left if not side else {"first": left, "second": _split(side, "column"), "direction": "row",
                                  "splitPercentage": 70.0}
    return {"configById": config, "globalVariables": {}, "userNodes": {}, "linkedGlobalVariables": [],
            "playbackConfig": {"speed": 1.0}, "layout": tree}


def find_log(source: str | Path) -> Path:
    """The run.mcap a run folder holds, or the given .mcap file."""
    source = Path(source)
    if source.is_dir():
        if (source / "run.mcap").is_file():
            return source / "run.mcap"
        raise MjbenchInputError(f"{source}: no run.mcap in this folder; give a run folder or its run.mcap "
                                "(a compare folder holds one per arm: DIR/adaptive_on)")
    if not source.is_file():
        raise MjbenchInputError(f"{source}: no such file or folder; give a run folder or its run.mcap")
    return source


def write_layout(source: str | Path, out: str | Path | None = None) -> Path:
    """Write the layout of a run folder's (or a log's) run.mcap; default: next to the log, foxglove_layout.json."""
    from mjbench.io.atomic import write_text_atomic

    log = find_log(source)
    layout = run_layout(log_fields(log))
    target = Path(out) if out is not None else log.with_name("foxglove_layout.json")
    write_text_atomic(target, json.dumps(layout, indent=2) + "\n")
    return target


def register_layout_command(subparsers) -> None:
    """``mjbench layout RUN_DIR_OR_LOG [--out FILE.json]``."""
    parser = subparsers.add_parser("layout", help="write a Foxglove layout (plots, 3-D scene, events) for a run log")
    parser.add_argument("source", metavar="RUN_DIR_OR_LOG", help="a run folder or its run.mcap")
    parser.add_argument("--out", help="the layout JSON to write (default: foxglove_layout.json next to the log)")

    def command_layout(args) -> int:
        target = write_layout(args.source, args.out)
        print(f"wrote {target}: in Foxglove open the log, then Layouts -> Import from file... and pick it")
        return 0

    parser.set_defaults(handler=command_layout)
