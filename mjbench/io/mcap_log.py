"""The run log: an MCAP file written as the run goes (a runner sink), readable however it ends.

:class:`McapSink` implements the sink protocol of :func:`mjbench.sim.runner.run_scenario`
(``start(RunContext)``, ``record(dispatcher, data)`` at every record instant,
``finish(RunStatus)`` however the run ends). Layout of ``run.mcap`` (docs/evidence.md):

* messages, JSON with JSON-schema schemas (Foxglove's conventions: ``timestamp`` as
  ``{sec, nsec}``), ``log_time`` = ``publish_time`` = simulation time in nanoseconds:

  ``/agents/NAME``  one per agent per record instant: y, y_r, e = y - y0, y~ = y - y_r,
                    theta, u, What, ||What||, W_max, z, x_r, z_r, the measured state, and
                    the friction and cable forces the plant applied (:mod:`mjbench.io.forces`)
  ``/leader``       y0 and the command c
  ``/plant/state``  MuJoCo's qpos, qvel, act, ctrl (enough to render without re-simulating)
  ``/events``       adaptation switched on/off, stop and cart contacts (first contact and
                    its end), a pendulum past PENDULUM_LIMIT_DEG and back, how the run ended
  ``/log``          the same events as ``foxglove.Log`` (Foxglove's Log panel)
  ``/scene``        ``foxglove.SceneUpdate``: the carts, rods, stops and the leader's targets
                    (Foxglove's 3-D panel), every SCENE_PERIOD_S

* metadata ``mjbench.run``: the scenario as YAML (every default explicit), seed, MuJoCo,
  mjbench and Python versions, agents and their indices, periods, the design report;
  ``mjbench.end`` (written last): how the run ended;
* attachments ``plant.xml`` (the compiled MJCF, ``Plant.to_xml()``) and ``scenario.yaml``.

Written as it goes: the current chunk is closed and the file flushed every FLUSH_PERIOD_S of
simulation time, so a process killed with SIGKILL leaves every closed chunk readable with a
streaming (non-seeking) reader; Ctrl-C, SIGTERM and exceptions reach ``finish``, which writes
the summary and footer. SIGINT/SIGTERM are held back while a record is being written, so an
interrupt never lands in the middle of an MCAP record.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import platform as _platform
import signal
import threading
from pathlib import Path

import numpy as np

from mjbench import __version__

SCHEMA_VERSION = "1"
PENDULUM_LIMIT_DEG = 20.0  # Quanser's own safety limit for the IP02 pendulums (REFERENCE.md Sec. 1)
PENDULUM_LIMIT_RAD = math.radians(PENDULUM_LIMIT_DEG)
FLUSH_PERIOD_S = 1.0  # close a chunk and flush the file at least this often (simulation time)
SCENE_PERIOD_S = 0.05  # 20 Hz 3-D scene for Foxglove
CHUNK_SIZE_BYTES = 8 * 1024 * 1024  # large: chunks are closed by FLUSH_PERIOD_S, not by size

TOPIC_LEADER = "/leader"
TOPIC_STATE = "/plant/state"
TOPIC_EVENTS = "/events"
TOPIC_LOG = "/log"
TOPIC_SCENE = "/scene"
METADATA_RUN = "mjbench.run"
METADATA_END = "mjbench.end"
ATTACHMENT_MJCF = "plant.xml"
ATTACHMENT_SCENARIO = "scenario.yaml"
FRAME_ID = "world"


def agent_topic(name: str) -> str:
    return f"/agents/{name}"


def to_ns(t: float) -> int:
    """Simulation time (s) as MCAP log time (ns)."""
    return int(round(float(t) * 1e9))


def stamp(t: float) -> dict:
    """Foxglove's time object."""
    ns = max(0, to_ns(t))
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


# --------------------------------------------------------------------------------------
# JSON schemas


def _number(description: str = "") -> dict:
    return {"type": "number", "description": description} if description else {"type": "number"}


def _nullable_number(description: str) -> dict:
    return {"type": ["number", "null"], "description": description}


def _array(items: dict, description: str) -> dict:
    return {"type": "array", "items": items, "description": description}


_TIME = {
    "type": "object",
    "title": "time",
    "properties": {"sec": {"type": "integer", "minimum": 0}, "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}},
    "description": "simulation time",
}


def _object(title: str, description: str, properties: dict) -> dict:
    return {
        "title": title,
        "description": description,
        "type": "object",
        "properties": properties,
        "required": list(properties),
    }


AGENT_SCHEMA = _object(
    "mjbench.AgentState",
    "One agent at a record instant (SI units: m, rad, V, N)",
    {
        "timestamp": _TIME,
        "time_s": _number("simulation time (s)"),
        "y_m": _number("output y_i: cart displacement from its start (m), MuJoCo's true state"),
        "y_ref_m": _number("reference-model output y_ri (m)"),
        "e_m": _number("tracking error e_i = y_i - y0 (m)"),
        "y_tilde_m": _number("reference-model error y~_i = y_i - y_ri (m, eq. 2.16)"),
        "theta_rad": _nullable_number("pendulum angle (rad, 0 upright); null for a bare cart"),
        "u_v": _number("motor voltage applied (V, after the +/-10 V limit)"),
        "u_commanded_v": _nullable_number("voltage the controller asked for (V), when the dispatcher reports it"),
        "W_hat": _array(_number(), "estimated weights What_i (column)"),
        "W_hat_norm": _number("||What_i|| (Frobenius)"),
        "W_max": _number("projection bound W_max"),
        "z": _number("distributed integrator state z_i (m s)"),
        "x_r": _array(_number(), "reference-model state x_ri"),
        "z_r": _number("reference-model integrator state z_ri (m s)"),
        "x_measured": _array(_number(), "the state the controller measured (encoders, filtered velocities)"),
        "friction_n": _number("LuGre friction force on the cart (N, +x)"),
        "cable_n": _number("cable force on the cart: spring + damper + dry drag (N, +x)"),
        "adaptation_on": {"type": "boolean", "description": "adaptive augmentation active"},
    },
)

_BASE_AGENT_KEYS = ("timestamp", "time_s", "y_m", "y_ref_m", "e_m", "y_tilde_m", "theta_rad", "u_v", "u_commanded_v",
                    "x_measured", "friction_n", "cable_n", "adaptation_on")


def agent_schema(law_fields=None) -> dict:
    """The ``/agents/NAME`` schema: the plant's and dispatcher's signals plus the law's declared
    fields (:attr:`mjbench.laws.Law.fields`; the thesis law's by default, i.e. AGENT_SCHEMA)."""
    if law_fields is None:
        return AGENT_SCHEMA
    properties = {key: AGENT_SCHEMA["properties"][key] for key in _BASE_AGENT_KEYS}
    properties["y_ref_m"] = _nullable_number("the reference y_ri the law tracks (m); null if it reports none")
    properties["y_tilde_m"] = _nullable_number("y~_i = y_i - y_ri (m); null if the law reports no reference")
    for f in law_fields:
        unit = f" ({f.unit})" if f.unit else ""
        description = f"law field: {f.description}{unit}"
        properties[f.name] = _array(_number(), description) if f.size != 1 else _nullable_number(description)
    return _object("mjbench.AgentState", "One agent at a record instant (SI units: m, rad, V, N)", properties)


LEADER_SCHEMA = _object(
    "mjbench.Leader",
    "The leader at a record instant",
    {"timestamp": _TIME, "time_s": _number(), "y0_m": _number("leader output y0 (m)"), "c_m": _number("command c (m)")},
)

STATE_SCHEMA = _object(
    "mjbench.PlantState",
    "MuJoCo state at a record instant (before the step from time_s)",
    {
        "timestamp": _TIME,
        "time_s": _number(),
        "qpos": _array(_number(), "data.qpos"),
        "qvel": _array(_number(), "data.qvel"),
        "act": _array(_number(), "data.act (LuGre bristle states)"),
        "ctrl": _array(_number(), "data.ctrl (motor voltages held over the step)"),
    },
)

EVENT_SCHEMA = _object(
    "mjbench.Event",
    "Something that happened during the run",
    {
        "timestamp": _TIME,
        "time_s": _number(),
        "kind": {"type": "string", "description": "adaptation_on, stop_contact, cart_contact, pendulum_limit, ..._cleared, run_end, ..."},
        "agent": {"type": "string", "description": "agent(s) concerned, '' for the whole plant"},
        "detail": {"type": "string"},
        "source": {"type": "string", "description": "mcap_sink (detected at a record instant) or runner"},
    },
)

LOG_SCHEMA = _object(
    "foxglove.Log",
    "A log message",
    {
        "timestamp": _TIME,
        "level": {
            "title": "foxglove.LogLevel",
            "oneOf": [
                {"title": "UNKNOWN", "const": 0},
                {"title": "DEBUG", "const": 1},
                {"title": "INFO", "const": 2},
                {"title": "WARNING", "const": 3},
                {"title": "ERROR", "const": 4},
                {"title": "FATAL", "const": 5},
            ],
        },
        "message": {"type": "string"},
        "name": {"type": "string"},
        "file": {"type": "string"},
        "line": {"type": "integer", "minimum": 0},
    },
)

_VECTOR3 = _object("foxglove.Vector3", "", {"x": _number(), "y": _number(), "z": _number()})
_QUATERNION = _object("foxglove.Quaternion", "", {"x": _number(), "y": _number(), "z": _number(), "w": _number()})
_POSE = _object("foxglove.Pose", "", {"position": _VECTOR3, "orientation": _QUATERNION})
_COLOR = _object("foxglove.Color", "", {"r": _number(), "g": _number(), "b": _number(), "a": _number()})
_DURATION = {
    "type": "object",
    "title": "duration",
    "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}},
}
_OTHER_PRIMITIVES = ("arrows", "lines", "triangles", "models")
SCENE_SCHEMA = _object(
    "foxglove.SceneUpdate",
    "An update to the entities displayed in a 3D scene",
    {
        "deletions": _array(
            _object("foxglove.SceneEntityDeletion", "", {"timestamp": _TIME, "type": {"type": "integer"}, "id": {"type": "string"}}),
            "Scene entities to delete",
        ),
        "entities": _array(
            _object(
                "foxglove.SceneEntity",
                "A visual element in a 3D scene",
                {
                    "timestamp": _TIME,
                    "frame_id": {"type": "string"},
                    "id": {"type": "string"},
                    "lifetime": _DURATION,
                    "frame_locked": {"type": "boolean"},
                    "metadata": _array(_object("foxglove.KeyValuePair", "", {"key": {"type": "string"}, "value": {"type": "string"}}), ""),
                    **{name: _array({"type": "object"}, "unused") for name in _OTHER_PRIMITIVES},
                    "cubes": _array(_object("foxglove.CubePrimitive", "", {"pose": _POSE, "size": _VECTOR3, "color": _COLOR}), ""),
                    "spheres": _array(_object("foxglove.SpherePrimitive", "", {"pose": _POSE, "size": _VECTOR3, "color": _COLOR}), ""),
                    "cylinders": _array(
                        _object(
                            "foxglove.CylinderPrimitive",
                            "",
                            {"pose": _POSE, "size": _VECTOR3, "bottom_scale": _number(), "top_scale": _number(), "color": _COLOR},
                        ),
                        "",
                    ),
                    "texts": _array(
                        _object(
                            "foxglove.TextPrimitive",
                            "",
                            {
                                "pose": _POSE,
                                "billboard": {"type": "boolean"},
                                "font_size": _number(),
                                "scale_invariant": {"type": "boolean"},
                                "color": _COLOR,
                                "text": {"type": "string"},
                            },
                        ),
                        "",
                    ),
                },
            ),
            "Scene entities to add or replace",
        ),
    },
)


# --------------------------------------------------------------------------------------
# helpers


_HELD_SIGNALS = tuple(getattr(signal, name) for name in ("SIGINT", "SIGTERM") if hasattr(signal, name))


@contextlib.contextmanager
def _signals_held(deliver: bool = True):
    """Hold SIGINT/SIGTERM back for the block; deliver them to their own handlers right after it.

    Python runs signal handlers between bytecodes of the main thread, so a Ctrl-C could raise
    KeyboardInterrupt in the middle of an MCAP record. The block swaps the handlers for one
    that only notes the signal (signals already received but not yet handled are caught too),
    then restores them and calls the handler of each noted signal (``deliver=False`` drops
    them). Off the main thread Python never raises KeyboardInterrupt, so nothing is needed.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []
    previous: dict[int, object] = {}
    try:
        for signum in _HELD_SIGNALS:
            previous[signum] = signal.signal(signum, lambda number, frame: caught.append(number))
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler if handler is not None else signal.SIG_DFL)
        if deliver:
            for signum in dict.fromkeys(caught):
                handler = previous.get(signum)
                if callable(handler):
                    handler(signum, None)  # e.g. KeyboardInterrupt, now outside the record
                elif handler in (signal.SIG_DFL, None):
                    os.kill(os.getpid(), signum)


def _finite_or_none(value):
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, list):
        return [_finite_or_none(v) for v in value]
    if isinstance(value, dict):
        return {k: _finite_or_none(v) for k, v in value.items()}
    return value


def _dumps(message: dict) -> bytes:
    """Compact JSON; floats as Python's shortest round-trip repr (exact on reading back)."""
    text = json.dumps(message, separators=(",", ":"))
    if "NaN" in text or "Infinity" in text:  # not JSON: write null instead
        text = json.dumps(_finite_or_none(message), separators=(",", ":"), allow_nan=False)
    return text.encode()


def _floats(values) -> list:
    return [float(v) for v in np.asarray(values, dtype=float).reshape(-1)]


def _color(rgba) -> dict:
    r, g, b, a = (float(v) for v in rgba)
    return {"r": r, "g": g, "b": b, "a": a}


def _pose(position, quaternion_wxyz) -> dict:
    w, x, y, z = (float(v) for v in quaternion_wxyz)
    return {
        "position": {"x": float(position[0]), "y": float(position[1]), "z": float(position[2])},
        "orientation": {"x": x, "y": y, "z": z, "w": w},
    }


class _SceneBuilder:
    """foxglove.SceneUpdate messages of the plant's geoms (boxes, capsules, cylinders, spheres)."""

    def __init__(self, plant, names):
        import mujoco

        self._mujoco = mujoco
        model = plant.model
        self.geoms = []
        kinds = {
            int(mujoco.mjtGeom.mjGEOM_BOX): "cubes",
            int(mujoco.mjtGeom.mjGEOM_CAPSULE): "cylinders",
            int(mujoco.mjtGeom.mjGEOM_CYLINDER): "cylinders",
            int(mujoco.mjtGeom.mjGEOM_SPHERE): "spheres",
            int(mujoco.mjtGeom.mjGEOM_ELLIPSOID): "spheres",
        }
        for g in range(model.ngeom):
            kind = kinds.get(int(model.geom_type[g]))
            if kind is None:
                continue  # planes (the floor), meshes: Foxglove draws its own grid
            size = model.geom_size[g]
            if kind == "cubes":
                extent = {"x": 2 * size[0], "y": 2 * size[1], "z": 2 * size[2]}
            elif kind == "cylinders":
                extent = {"x": 2 * size[0], "y": 2 * size[0], "z": 2 * size[1]}
            elif int(model.geom_type[g]) == int(mujoco.mjtGeom.mjGEOM_SPHERE):
                extent = {"x": 2 * size[0], "y": 2 * size[0], "z": 2 * size[0]}
            else:
                extent = {"x": 2 * size[0], "y": 2 * size[1], "z": 2 * size[2]}
            material = int(model.geom_matid[g])
            rgba = model.mat_rgba[material] if material >= 0 else model.geom_rgba[g]
            self.geoms.append((g, kind, {k: float(v) for k, v in extent.items()}, _color(rgba)))
        carts = [plant.cart(name) for name in names]
        self.labels = [(name, c.cart_geom) for name, c in zip(names, carts)]
        self.targets = [(c.start_position_m, c.cart_geom, model.geom_size[c.cart_geom].copy()) for c in carts]
        self._quat = np.zeros(4)

    def message(self, t: float, data, y0: float) -> dict:
        mujoco = self._mujoco
        primitives = {"cubes": [], "cylinders": [], "spheres": []}
        quat = self._quat
        for g, kind, extent, color in self.geoms:
            mujoco.mju_mat2Quat(quat, data.geom_xmat[g])
            item = {"pose": _pose(data.geom_xpos[g], quat), "size": extent, "color": color}
            if kind == "cylinders":
                item["bottom_scale"] = 1.0
                item["top_scale"] = 1.0
            primitives[kind].append(item)
        identity = (1.0, 0.0, 0.0, 0.0)
        for start, geom, half in self.targets:  # where the leader asks each cart to be (start + y0)
            position = data.geom_xpos[geom]
            primitives["cubes"].append(
                {
                    "pose": _pose((start + y0, position[1], position[2]), identity),
                    "size": {"x": 0.01, "y": float(2 * half[1] + 0.01), "z": float(2 * half[2] + 0.03)},
                    "color": {"r": 0.1, "g": 0.8, "b": 0.2, "a": 0.6},
                }
            )
        texts = [
            {
                "pose": _pose((data.geom_xpos[g][0], data.geom_xpos[g][1], data.geom_xpos[g][2] + 0.08), identity),
                "billboard": True,
                "font_size": 14.0,
                "scale_invariant": True,
                "color": {"r": 1.0, "g": 1.0, "b": 1.0, "a": 1.0},
                "text": name,
            }
            for name, g in self.labels
        ]
        entity = {
            "timestamp": stamp(t),
            "frame_id": FRAME_ID,
            "id": "plant",
            "lifetime": {"sec": 0, "nsec": 0},
            "frame_locked": False,
            "metadata": [],
            **{name: [] for name in _OTHER_PRIMITIVES},
            **primitives,
            "texts": texts,
        }
        return {"deletions": [], "entities": [entity]}


def _is_thesis_layout(fields) -> bool:
    return tuple(f.name for f in fields) == ("W_hat", "W_hat_norm", "W_max", "z", "x_r", "z_r")


_LOG_LEVELS = {"run_end": 2, "adaptation_on": 2, "adaptation_off": 2}


class McapSink:
    """Write DIR/run.mcap as the run goes (see the module docstring).

    Args:
        path: the MCAP file to write (its folder is created at ``start``).
        flush_period_s: close a chunk and flush at least this often (simulation seconds).
        scene_period_s: period of the ``/scene`` messages (0 or None: no scene).
        pendulum_limit_rad: |theta| beyond which a ``pendulum_limit`` event is logged (default:
            the scenario's ``safety.pendulum_limit_rad`` if it has one, else PENDULUM_LIMIT_DEG).
    """

    def __init__(
        self,
        path,
        *,
        flush_period_s: float = FLUSH_PERIOD_S,
        scene_period_s: float | None = SCENE_PERIOD_S,
        pendulum_limit_rad: float | None = None,
    ):
        self.path = Path(path)
        self.flush_period_s = float(flush_period_s)
        self.scene_period_s = scene_period_s
        self.pendulum_limit_rad = pendulum_limit_rad
        self.records = 0
        self.last_time_s = 0.0
        self._writer = None
        self._stream = None
        self._finished = False

    # ----------------------------------------------------------------- protocol

    def start(self, context) -> None:
        import mujoco
        from mcap.writer import CompressionType, Writer

        from mjbench.io.forces import AppliedForces
        from mjbench.sim.report import scenario_yaml

        scenario, plant, names = context.scenario, context.plant, tuple(context.names)
        self.names = names
        if self.pendulum_limit_rad is None:  # the scenario's safety limit where it has one, else Quanser's 20 deg
            safety = getattr(scenario, "safety", None)
            self.pendulum_limit_rad = float(getattr(safety, "pendulum_limit_rad", PENDULUM_LIMIT_RAD))
        carts = [plant.cart(name) for name in names]
        self._slides = np.array([c.slide_qpos for c in carts])
        self._hinges = [c.hinge_qpos for c in carts]
        self._cart_of_geom = {c.cart_geom: name for name, c in zip(names, carts)}
        self._stop_geoms = set(int(g) for g in plant.stop_geoms)
        self._stop_side = {int(plant.stop_geoms[0]): "left", int(plant.stop_geoms[-1]): "right"}
        self._forces = AppliedForces(plant, scenario, names)
        self._scene = _SceneBuilder(plant, names) if self.scene_period_s else None
        self._active: dict[tuple[str, str], float] = {}
        self._adaptation_on: bool | None = None
        period = scenario.control.period_s * context.record_every
        self.record_period_s = period
        self._scene_every = max(1, int(round(self.scene_period_s / period))) if self.scene_period_s else 0
        self._flush_every = max(1, int(round(self.flush_period_s / period)))

        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._stream = open(self.path, "wb")
        writer = Writer(self._stream, chunk_size=CHUNK_SIZE_BYTES, compression=CompressionType.ZSTD)
        self._writer = writer
        writer.start(profile="", library=f"mjbench {__version__}")
        laws = list(getattr(context, "laws", ()) or ())
        self._law_fields = tuple(getattr(laws[0], "fields", ())) if laws else None
        yaml_text = scenario_yaml(scenario)
        layout = [
            {
                "name": name,
                "start_position_m": c.start_position_m,
                "slide_qpos": c.slide_qpos,
                "slide_dof": c.slide_dof,
                "hinge_qpos": c.hinge_qpos,
                "cart_geom": c.cart_geom,
                "has_pendulum": c.has_pendulum,
            }
            for name, c in zip(names, carts)
        ]
        writer.add_metadata(
            METADATA_RUN,
            {
                "schema_version": SCHEMA_VERSION,
                "scenario_name": scenario.name,
                "scenario_yaml": yaml_text,
                "seed": str(scenario.seed),
                "mujoco_version": mujoco.__version__,
                "mjbench_version": __version__,
                "python_version": _platform.python_version(),
                "agents": json.dumps(layout),
                "stop_geoms": json.dumps(sorted(self._stop_geoms)),
                "record_period_s": repr(period),
                "control_period_s": repr(scenario.control.period_s),
                "timestep_s": repr(scenario.physics.timestep_s),
                "duration_s": repr(scenario.duration),
                "pendulum_limit_rad": repr(self.pendulum_limit_rad),
                "design": json.dumps(context.design, default=str),
                "law": str(getattr(context, "law", "thesis")),
                "law_settings": json.dumps(getattr(context, "law_settings", {}), default=str),
                "law_fields": json.dumps([{"name": f.name, "unit": f.unit, "description": f.description,
                                           "size": f.size} for f in (self._law_fields or ())]),
            },
        )
        writer.add_attachment(0, 0, ATTACHMENT_MJCF, "application/xml", plant.to_xml().encode())
        writer.add_attachment(0, 0, ATTACHMENT_SCENARIO, "application/yaml", yaml_text.encode())
        self._channels = {}
        schema = agent_schema(None if self._law_fields is None or _is_thesis_layout(self._law_fields) else self._law_fields)
        for name in names:
            self._channels[agent_topic(name)] = self._channel(agent_topic(name), schema)
        for topic, schema in (
            (TOPIC_LEADER, LEADER_SCHEMA),
            (TOPIC_STATE, STATE_SCHEMA),
            (TOPIC_EVENTS, EVENT_SCHEMA),
            (TOPIC_LOG, LOG_SCHEMA),
        ):
            self._channels[topic] = self._channel(topic, schema)
        if self._scene is not None:
            self._channels[TOPIC_SCENE] = self._channel(TOPIC_SCENE, SCENE_SCHEMA)
        self._stream.flush()

    def record(self, dispatcher, data) -> None:
        if self._writer is None or self._finished:
            return
        with _signals_held():
            self._record(dispatcher, data)

    def event(self, event) -> None:
        """An event found by the runner (``mjbench.adverse.monitors.Event``-like): log it once."""
        if self._writer is None or self._finished:
            return
        kind, agent = str(event.kind), str(getattr(event, "agent", ""))
        with _signals_held():
            base = kind[: -len("_cleared")] if kind.endswith("_cleared") else kind
            if base in ("stop_contact", "cart_contact", "pendulum_limit"):
                key = (base, agent)
                if kind.endswith("_cleared"):
                    if key not in self._active:
                        return
                    del self._active[key]
                else:
                    if key in self._active:
                        return
                    self._active[key] = float(event.time_s)
            self._event(float(event.time_s), kind, agent, str(getattr(event, "detail", "")), "runner")

    def finish(self, status) -> None:
        if self._writer is None or self._finished:
            return
        # a second Ctrl-C while an interrupted run closes its log is dropped: it is stopping already
        with _signals_held(deliver=str(getattr(status, "state", "")) != "interrupted"):
            self._finished = True
            try:
                t = float(getattr(status, "time_s", self.last_time_s))
                state = str(getattr(status, "state", "unknown"))
                reason = str(getattr(status, "reason", ""))
                self._event(max(t, self.last_time_s), "run_end", "", f"{state} at t = {t:.3f} s" + (f": {reason}" if reason else ""), "mcap_sink")
                self._writer.add_metadata(
                    METADATA_END,
                    {"state": state, "time_s": repr(t), "reason": reason, "records": str(self.records),
                     "last_record_time_s": repr(self.last_time_s)},
                )
                self._writer.finish()
            finally:
                self._stream.close()

    # ----------------------------------------------------------------- internals

    def _channel(self, topic: str, schema: dict) -> int:
        schema_id = self._writer.register_schema(schema["title"], "jsonschema", json.dumps(schema).encode())
        return self._writer.register_channel(topic, "json", schema_id)

    def _write(self, topic: str, t: float, message: dict) -> None:
        ns = max(0, to_ns(t))
        self._writer.add_message(self._channels[topic], log_time=ns, publish_time=ns, data=_dumps(message))

    def _flush(self) -> None:
        flush = getattr(self._writer, "flush", None)
        if flush is not None:  # mcap >= 1.6
            flush()
        else:
            self._writer._Writer__finalize_chunk()
            self._stream.flush()

    def _record(self, dispatcher, data) -> None:
        latest = dispatcher.latest
        t = float(latest.time_s)
        ts = stamp(t)
        qpos = data.qpos
        y = qpos[self._slides]
        y0 = float(latest.leader_output_m)
        references = np.asarray(latest.reference_outputs, dtype=float)
        voltages = np.asarray(latest.voltages_v, dtype=float)
        commanded = getattr(latest, "commanded_voltages_v", None)
        norms = dispatcher.weight_norms()
        friction, cable = self._forces.evaluate(data)
        on = bool(latest.adaptation_on)
        fields = self._law_fields
        for k, (name, agent) in enumerate(zip(self.names, dispatcher.agents)):
            hinge = self._hinges[k]
            yk, yr = float(y[k]), float(references[k])
            message = {
                "timestamp": ts,
                "time_s": t,
                "y_m": yk,
                "y_ref_m": yr,
                "e_m": yk - y0,
                "y_tilde_m": yk - yr,
                "theta_rad": float(qpos[hinge]) if hinge is not None else None,
                "u_v": float(voltages[k]),
                "u_commanded_v": float(commanded[k]) if commanded is not None else None,
            }
            if fields is None:  # an agent object without declared fields: the thesis' states
                message.update({"W_hat": _floats(agent.W_hat), "W_hat_norm": float(norms[k]), "W_max": float(agent.W_max),
                                "z": float(agent.z), "x_r": _floats(agent.xr), "z_r": float(agent.zr)})
            else:
                values = agent.log()
                for f in fields:
                    value = values.get(f.name)
                    if f.size == 1:
                        message[f.name] = None if value is None else float(value)
                    else:
                        message[f.name] = [] if value is None else _floats(value)
            message.update({
                "x_measured": _floats(latest.measurements[k]) if latest.measurements else [],
                "friction_n": float(friction[k]),
                "cable_n": float(cable[k]),
                "adaptation_on": on,
            })
            self._write(agent_topic(name), t, message)
        self._write(TOPIC_LEADER, t, {"timestamp": ts, "time_s": t, "y0_m": y0, "c_m": float(latest.command_m)})
        self._write(
            TOPIC_STATE,
            t,
            {"timestamp": ts, "time_s": t, "qpos": _floats(qpos), "qvel": _floats(data.qvel), "act": _floats(data.act),
             "ctrl": _floats(data.ctrl)},
        )
        self._detect_events(t, on, qpos, data)
        if self._scene is not None and self.records % self._scene_every == 0:
            self._write(TOPIC_SCENE, t, self._scene.message(t, data, y0))
        self.records += 1
        self.last_time_s = t
        if self.records % self._flush_every == 0:
            self._flush()  # closes the chunk and flushes the file: readable after a SIGKILL

    def _detect_events(self, t: float, adaptation_on: bool, qpos, data) -> None:
        if adaptation_on != self._adaptation_on:
            if self._adaptation_on is not None or adaptation_on:
                kind = "adaptation_on" if adaptation_on else "adaptation_off"
                detail = "adaptive augmentation switched on" if adaptation_on else "adaptive augmentation switched off"
                self._event(t, kind, "", detail, "mcap_sink")
            self._adaptation_on = adaptation_on
        now: dict[tuple[str, str], str] = {}
        for k, name in enumerate(self.names):
            hinge = self._hinges[k]
            if hinge is not None and abs(float(qpos[hinge])) > self.pendulum_limit_rad:
                now[("pendulum_limit", name)] = (
                    f"|theta| = {math.degrees(abs(float(qpos[hinge]))):.1f} deg > {math.degrees(self.pendulum_limit_rad):g} deg"
                )
        if data.ncon:
            cart_of_geom, stops = self._cart_of_geom, self._stop_geoms
            for g1, g2 in data.contact.geom[: data.ncon].tolist():
                a, b = cart_of_geom.get(g1), cart_of_geom.get(g2)
                if a and b:
                    now.setdefault(("cart_contact", "+".join(sorted((a, b)))), f"carts {a} and {b} touch")
                elif a and g2 in stops:
                    now.setdefault(("stop_contact", a), f"{a} touches the {self._stop_side[g2]} stop")
                elif b and g1 in stops:
                    now.setdefault(("stop_contact", b), f"{b} touches the {self._stop_side[g1]} stop")
        for key, detail in now.items():
            if key not in self._active:
                self._active[key] = t
                self._event(t, key[0], key[1], detail, "mcap_sink")
        for key in [key for key in self._active if key not in now]:
            since = self._active.pop(key)
            self._event(t, f"{key[0]}_cleared", key[1], f"since t = {since:.3f} s", "mcap_sink")

    def _event(self, t: float, kind: str, agent: str, detail: str, source: str) -> None:
        ts = stamp(t)
        self._write(
            TOPIC_EVENTS, t, {"timestamp": ts, "time_s": t, "kind": kind, "agent": agent, "detail": detail, "source": source}
        )
        level = _LOG_LEVELS.get(kind, 2 if kind.endswith("_cleared") else 3)
        text = f"{kind} {agent}: {detail}".replace("  ", " ") if agent else f"{kind}: {detail}"
        self._write(TOPIC_LOG, t, {"timestamp": ts, "level": level, "message": text, "name": "mjbench", "file": "", "line": 0})


__all__ = [
    "McapSink",
    "PENDULUM_LIMIT_DEG",
    "PENDULUM_LIMIT_RAD",
    "FLUSH_PERIOD_S",
    "SCENE_PERIOD_S",
    "agent_topic",
    "to_ns",
    "stamp",
]
