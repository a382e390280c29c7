"""The run log: an MCAP file written as the run goes (a runner sink), readable however it ends.

:class:`McapSink` implements the sink protocol of :func:`mjbench.runner.run_scenario`
(``start(RunContext)``, ``advance(store)`` with the run's record store between chunks of
steps, ``finish(RunStatus)`` however the run ends; ``record(dispatcher, data)`` records one
instant itself, for a plant stepped by hand). Layout of ``run.mcap`` (docs/evidence.md):

* ``log_time`` = ``publish_time`` = simulation time in nanoseconds; every message also has its
  ``timestamp`` (sec, nanosec);
* the high-rate channels are ROS 2 messages (``ros2msg`` schema, ``cdr`` encoding) of one
  fixed layout per channel (:mod:`mjbench.io.cdr`), encoded a chunk at a time with numpy:

  ``/agents/NAME``  ``mjbench_msgs/msg/AgentState``, one per agent per record instant: y,
                    y_r, e = y - y0, y~ = y - y_r, theta (NaN for a bare cart), u applied and
                    commanded, the law's declared fields (the thesis law: w_hat, w_hat_norm,
                    w_max, z, x_r, z_r; names in ROS 2's lower case, the mapping in the
                    ``law_fields`` metadata), the measured state, the friction and cable forces
                    the plant applied (:mod:`mjbench.io.forces`), adaptation_on
  ``/leader``       ``mjbench_msgs/msg/Leader``: y0 and the command c
  ``/plant/state``  ``mjbench_msgs/msg/PlantState``: MuJoCo's qpos, qvel, act, ctrl (enough to
                    render without re-simulating)

* the occasional ones are JSON with JSON schemas (Foxglove's own schemas where there is one):

  ``/events``       every event of the run as its watch, fault injector and schedule found
                    it (:mod:`mjbench.stepping.watch`; the same list as metrics.json's
                    ``events``): contacts and a pendulum past its limit (start and end),
                    saturation, faults, adaptation switched on, and how the run ended
  ``/log``          the same events as ``foxglove.Log`` (Foxglove's Log panel)
  ``/scene``        ``foxglove.SceneUpdate``: the carts, rods, stops and the leader's targets
                    (Foxglove's 3-D panel), every SCENE_PERIOD_S

* metadata ``mjbench.run`` (``schema_version`` 2; 1 was JSON everywhere, still read by
  :mod:`mjbench.io.replay`): the scenario as YAML (every default explicit), seed, MuJoCo,
  mjbench and Python versions, agents and their indices, periods, the design report, the law,
  its settings and fields; ``mjbench.end`` (written last): how the run ended;
* attachments ``plant.xml`` (the compiled MJCF, ``Plant.to_xml()``) and ``scenario.yaml``.

Written as it goes: every FLUSH_PERIOD_S of simulation time the rows recorded since are
encoded into one chunk (:class:`mjbench.io.mcap_writer.BlockWriter`) and the file flushed,
so a process killed with SIGKILL leaves every closed chunk readable with a streaming
(non-seeking) reader; Ctrl-C, SIGTERM and exceptions reach ``finish``, which writes the rows
left, the summary and the footer. SIGINT/SIGTERM are held back while a chunk is being
written, so an interrupt never lands in the middle of an MCAP record.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import platform as _platform
import queue
import signal
import threading
from pathlib import Path

import numpy as np

from mjbench import __version__
from mjbench.adverse.kinds import PENDULUM_LIMIT_DEG, PENDULUM_LIMIT_RAD
from mjbench.adverse.monitors import ContactRule
from mjbench.io.cdr import Field, MessageLayout, msg_field_name
from mjbench.io.mcap_writer import BlockWriter, FixedRows

SCHEMA_VERSION = "3"  # 1: JSON on every channel (before issue 11); 2: CDR channels /agents/NAME, /leader, /plant/state (before issue 24)
FLUSH_PERIOD_S = 1.0  # close a chunk and flush the file at least this often (simulation time)
SCENE_PERIOD_S = 0.05  # 20 Hz 3-D scene for Foxglove
WRITER_QUEUE = 2  # chunks the run may be ahead of the writer thread (each FLUSH_PERIOD_S of records)
SCENE_DECIMALS = 5  # the scene's positions (m) and quaternions to 1e-5: 10 um, about 2e-5 rad

TOPIC_RUN = "/run"
TOPIC_LEADER = "/leader"  # schema version 2 and before: the leader, the plant state and one channel per agent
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


def to_ns_many(times) -> np.ndarray:
    """:func:`to_ns` of many times (s) at once, clipped at 0: (T,) int64 ns (numpy rounds half to
    even as Python's round does)."""
    return np.maximum(0, np.rint(np.asarray(times, dtype=float) * 1e9)).astype(np.int64)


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


def _color(rgba) -> dict:
    r, g, b, a = (float(v) for v in rgba)
    return {"r": r, "g": g, "b": b, "a": a}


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

    def values(self, t: float, data, y0: float) -> list:
        """The numbers that change from one scene to the next, in the order :meth:`build` uses
        them: the stamp (sec, nsec), each geom's position and orientation (x, y, z, w), each
        leader target's position, each label's position; rounded to SCENE_DECIMALS (10 um, and
        1e-5 of a unit quaternion: what a viewer draws, with a fifth of the digits to store)."""
        ns = max(0, to_ns(t))
        out = [ns // 1_000_000_000, ns % 1_000_000_000]
        quat = self._quat
        xpos = data.geom_xpos
        for g, _, _, _ in self.geoms:
            self._mujoco.mju_mat2Quat(quat, data.geom_xmat[g])
            w, x, y, z = quat.tolist()
            out += xpos[g].tolist() + [x, y, z, w]
        for start, geom, _ in self.targets:  # where the leader asks each cart to be (start + y0)
            position = xpos[geom]
            out += [float(start + y0), float(position[1]), float(position[2])]
        for _, g in self.labels:
            position = xpos[g]
            out += [float(position[0]), float(position[1]), float(position[2] + 0.08)]
        return out[:2] + np.round(np.array(out[2:]), SCENE_DECIMALS).tolist()

    def values_matrix(self, ns, xpos, xquat, y0) -> tuple[list, np.ndarray]:
        """:meth:`values` for R scenes at once: ``ns`` (R,) their log times (:func:`to_ns_many`),
        ``xpos`` (R, ngeom, 3), ``xquat`` (R, ngeom, 4, w x y z), ``y0`` (R,) -> (the stamps
        [[sec, nsec]] and the (R, n) floats after them, in :meth:`values`' order; the same
        numbers, tested)."""
        ns = np.asarray(ns, dtype=np.int64)
        stamps = np.stack([ns // 1_000_000_000, ns % 1_000_000_000], axis=1).tolist()
        geoms = np.array([g for g, _, _, _ in self.geoms], dtype=int)
        quat = xquat[:, geoms][:, :, [1, 2, 3, 0]]  # x y z w
        columns = [np.concatenate([xpos[:, geoms], quat], axis=2).reshape(len(ns), -1)]
        for start, geom, _ in self.targets:
            columns.append(np.stack([start + y0, xpos[:, geom, 1], xpos[:, geom, 2]], axis=1))
        for _, g in self.labels:
            columns.append(np.stack([xpos[:, g, 0], xpos[:, g, 1], xpos[:, g, 2] + 0.08], axis=1))
        return stamps, np.round(np.concatenate(columns, axis=1), SCENE_DECIMALS)

    def encode_matrix(self, stamps: list, floats: np.ndarray) -> list[bytes]:
        """The messages of :meth:`values_matrix`'s output (as :meth:`encode_many` gives them). Numbers equal in every scene
        of the call (the static geoms, the carts' heights and orientations) are turned into text
        once and written into the template; only the others are formatted per scene."""
        R = len(stamps)
        if not R:
            return []
        if not np.isfinite(floats).all():
            return self.encode_many([stamp + row for stamp, row in zip(stamps, floats.tolist())])
        self._ensure_template(2 + floats.shape[1])
        constant = np.concatenate([[False, False], (floats == floats[0]).all(axis=0)])
        first = [stamps[0][0], stamps[0][1]] + floats[0].tolist()
        varying = [k for k in self._order if not constant[k]]
        pieces = self._pieces
        text = [pieces[0]]
        for j, k in enumerate(self._order):
            text.append(repr(first[k]).replace("%", "%%") if constant[k] else "%s")
            text.append(pieces[j + 1])
        template = "".join(text)
        rows = [stamp + row for stamp, row in zip(stamps, floats.tolist())]
        numbers = json.dumps([[row[k] for k in varying] for row in rows], separators=(",", ":"))
        if not varying:
            return [(template % ()).encode()] * R
        return [(template % tuple(part.split(","))).encode() for part in numbers[2:-2].split("],[")]

    def _ensure_template(self, count: int) -> None:
        if getattr(self, "_template", None) is not None:
            return
        marks = [json.dumps(f"\x00{k}\x00") for k in range(count)]
        text = json.dumps(self.build([json.loads(m) for m in marks]), separators=(",", ":")).replace("%", "%%")
        self._order = sorted(range(count), key=lambda k: text.index(marks[k]))  # the numbers in text order
        self._pieces = []
        rest = text
        for k in self._order:
            head, rest = rest.split(marks[k], 1)
            self._pieces.append(head)
        self._pieces.append(rest)
        self._template = "%s".join(self._pieces)

    def build(self, v) -> dict:
        """The SceneUpdate from :meth:`values` (or from placeholders, for :meth:`encoded`'s template)."""
        items = iter(v)
        take = lambda count: [next(items) for _ in range(count)]  # noqa: E731
        sec, nsec = take(2)
        primitives = {"cubes": [], "cylinders": [], "spheres": []}

        def pose(position, quaternion_xyzw):
            x, y, z = position
            qx, qy, qz, qw = quaternion_xyzw
            return {"position": {"x": x, "y": y, "z": z}, "orientation": {"x": qx, "y": qy, "z": qz, "w": qw}}

        for _, kind, extent, color in self.geoms:
            item = {"pose": pose(take(3), take(4)), "size": extent, "color": color}
            if kind == "cylinders":
                item["bottom_scale"] = 1.0
                item["top_scale"] = 1.0
            primitives[kind].append(item)
        identity = (0.0, 0.0, 0.0, 1.0)
        for _, _, half in self.targets:
            primitives["cubes"].append(
                {
                    "pose": pose(take(3), identity),
                    "size": {"x": 0.01, "y": float(2 * half[1] + 0.01), "z": float(2 * half[2] + 0.03)},
                    "color": {"r": 0.1, "g": 0.8, "b": 0.2, "a": 0.6},
                }
            )
        texts = [
            {
                "pose": pose(take(3), identity),
                "billboard": True,
                "font_size": 14.0,
                "scale_invariant": True,
                "color": {"r": 1.0, "g": 1.0, "b": 1.0, "a": 1.0},
                "text": name,
            }
            for name, _ in self.labels
        ]
        entity = {
            "timestamp": {"sec": sec, "nsec": nsec},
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

    def message(self, t: float, data, y0: float) -> dict:
        return self.build(self.values(t, data, y0))

    def encode_many(self, rows: list) -> list[bytes]:
        """The messages of many :meth:`values` lists: the numbers of all of them are turned into
        text by one ``json.dumps`` (in C) and put into a JSON template of the message; a row with
        a non-finite number takes the dictionary path (it becomes null)."""
        if not rows:
            return []
        self._ensure_template(len(rows[0]))
        order, template = self._order, self._template
        numbers = json.dumps([[row[k] for k in order] for row in rows], separators=(",", ":"))
        out = []
        for row, text in zip(rows, numbers[2:-2].split("],[")):
            if "NaN" in text or "Infinity" in text:
                out.append(_dumps(self.build(row)))
            else:
                out.append((template % tuple(text.split(","))).encode())
        return out


# --------------------------------------------------------------------------------------
# the record channel: one fixed-layout CDR message per record instant (mjbench.io.cdr)

RUN_TYPE = "mjbench_msgs/msg/Run"
AGENTS_TYPE = "mjbench_msgs/Agents"
AGENT_TYPE = "mjbench_msgs/AgentState"
LEADER_TYPE = "mjbench_msgs/Leader"
STATE_TYPE = "mjbench_msgs/PlantState"

_AGENT_HEAD = (
    Field("y_m", "float64", comment="output y_i: cart displacement from its start (m), MuJoCo's true state"),
    Field("y_ref_m", "float64", comment="the reference y_ri the law tracks (m); NaN if it reports none"),
    Field("theta_rad", "float64", comment="pendulum angle (rad, 0 upright); NaN for a bare cart"),
    Field("u_v", "float64", comment="motor voltage applied (V, after the voltage limit)"),
    Field("u_commanded_v", "float64", comment="voltage the law asked for (V)"),
)
_AGENT_TAIL = (
    Field("x_measured", "float64[]", comment="the state the law measured (encoders, filtered velocities)"),
    Field("friction_n", "float64", comment="LuGre friction force on the cart (N, +x)"),
    Field("cable_n", "float64", comment="cable force on the cart: spring + damper + dry drag (N, +x)"),
)
FILTERED_FIELD = Field("u_filtered_v", "float64",
                       comment="voltage after the safety filter, before the actuator faults and the limit (V); "
                               "u_commanded_v where the filter did not act")
DERIVED_FIELDS = ("e_m", "y_tilde_m")  # y - y0 and y - y_r: not logged, computed on reading (mjbench.io.replay)
_BASE_KEYS = {f.name for f in _AGENT_HEAD + _AGENT_TAIL + (FILTERED_FIELD,)} | set(DERIVED_FIELDS) | {"time_s",
                                                                                                   "adaptation_on"}


def _message_keys(names, reserved, clash) -> dict[str, str]:
    """{name: :func:`mjbench.io.cdr.msg_field_name` of it}; a key in ``reserved`` or shared by two
    names is refused with ValueError(``clash(name, the other name or the key, key)``)."""
    keys: dict[str, str] = {}
    for name in names:
        key = msg_field_name(name)
        other = [n for n, k in keys.items() if k == key]
        if key in reserved or other:
            raise ValueError(clash(name, other[0] if other else key, key))
        keys[name] = key
    return keys


def law_field_keys(fields) -> dict[str, str]:
    """{law field name: its name in an agent's part of the ``/run`` messages}
    (:func:`mjbench.io.cdr.msg_field_name`: ``W_hat`` -> ``w_hat``); a clash with another field is refused."""
    return _message_keys([f.name for f in fields], _BASE_KEYS, lambda name, other, key: (
        f"the law's field {name!r} would be logged as {key!r}, which {other!r} already is: rename one of them"))


def agent_keys(names) -> dict[str, str]:
    """{agent name: its field in ``/run.agents``} (:func:`mjbench.io.cdr.msg_field_name`); two
    agents that would share one are refused."""
    return _message_keys(names, (), lambda name, other, key: (
        f"agents {other!r} and {name!r} would both be logged as {key!r}: rename one of them"))


def agent_fields(fields, widths: dict[str, int], n_measured: int, *, filtered: bool = False) -> tuple:
    """One agent's part of the ``/run`` messages (``mjbench_msgs/AgentState``): the plant's and the
    dispatcher's signals plus its law's declared fields (``widths``: their sizes; 1 is a
    float64, else float64[]); with ``filtered`` (a run behind the safety filter) also ``u_filtered_v``."""
    keys = law_field_keys(fields)
    law = []
    for f in fields:
        unit = f" ({f.unit})" if f.unit else ""
        width = widths.get(f.name, 1)
        scalar = f.size == 1
        law.append(Field(keys[f.name], "float64" if scalar else "float64[]", 0 if scalar else width,
                         comment=f"law field {f.name}: {f.description}{unit}".replace("\n", " ")))
    tail = (Field("x_measured", "float64[]", n_measured, _AGENT_TAIL[0].comment),) + _AGENT_TAIL[1:]
    head = list(_AGENT_HEAD) + ([FILTERED_FIELD] if filtered else [])
    return tuple(head + law + list(tail))


def run_layout(agents: dict[str, tuple], model, *, with_qpos: bool) -> MessageLayout:
    """``/run``: one message per record instant (``agents``: {field name: its AgentState fields}).
    ``with_qpos``: also MuJoCo's qpos (where the agents' y_m and theta_rad do not cover it)."""
    state = [Field("qvel", "float64[]", model.nv, "data.qvel"),
             Field("act", "float64[]", model.na, "data.act (LuGre bristle states)"),
             Field("ctrl", "float64[]", model.nu, "data.ctrl (motor voltages held over the step)")]
    if with_qpos:
        state.insert(0, Field("qpos", "float64[]", model.nq, "data.qpos"))
    return MessageLayout(RUN_TYPE, [
        Field("timestamp", "time", comment="simulation time"),
        Field("time_s", "float64", comment="simulation time (s)"),
        Field("adaptation_on", "bool", comment="adaptive augmentation active"),
        Field("leader", "struct", type_name=LEADER_TYPE, comment="the leader", fields=(
            Field("y0_m", "float64", comment="leader output y0 (m)"), Field("c_m", "float64", comment="command c (m)"))),
        Field("agents", "struct", type_name=AGENTS_TYPE, comment="one part per agent", fields=tuple(
            Field(key, "struct", type_name=AGENT_TYPE, fields=fields) for key, fields in agents.items())),
        Field("plant", "struct", type_name=STATE_TYPE, fields=tuple(state),
              comment="MuJoCo's state at the record instant, inside the control callback; qpos is the agents' "
                      "y_m and theta_rad (at the agents' slide_qpos, hinge_qpos) unless logged here"),
    ])


def qpos_from_agents(plant, names) -> bool:
    """Whether the agents' ``y_m`` (= qpos at each slide) and ``theta_rad`` (= qpos at each hinge)
    hold the whole of MuJoCo's qpos (the builder's plants: only carts' slides and hinges)."""
    covered = set()
    for name in names:
        cart = plant.cart(name)
        covered.add(int(cart.slide_qpos))
        if cart.hinge_qpos is not None:
            covered.add(int(cart.hinge_qpos))
    return covered == set(range(plant.model.nq))


_LOG_LEVELS = {"run_end": 2, "adaptation_on": 2, "adaptation_off": 2}


class McapSink:
    """Write DIR/run.mcap as the run goes (see the module docstring).

    The runner gives it a record store (:mod:`mjbench.sim.recorder`) through ``advance``; it
    encodes FLUSH_PERIOD_S of rows at a time into one chunk. ``record(dispatcher, data)``
    records one instant itself (for a plant stepped by hand).

    Args:
        path: the MCAP file to write (its folder is created at ``start``).
        flush_period_s: close a chunk and flush at least this often (simulation seconds).
        scene_period_s: period of the ``/scene`` messages (0 or None: no scene).
        pendulum_limit_rad: the pendulum limit written in the log's metadata, which the plots and
            the layout draw (default: the scenario's ``safety.pendulum_limit_rad`` if it has one,
            else PENDULUM_LIMIT_DEG); the ``pendulum_limit`` events are the run monitor's.
        threaded: encode and write in a thread of its own (the default), which runs while the
            stepping thread is in MuJoCo (the bindings and the kernel's loop release the GIL);
            the file is the same byte for byte (tested). Rows are handed over a second at a
            time, at most WRITER_QUEUE chunks ahead of the file (what a SIGKILL can lose more).

    Attributes:
        records, last_time_s: the records written to the file so far, and the time of the last.
    """

    def __init__(
        self,
        path,
        *,
        flush_period_s: float = FLUSH_PERIOD_S,
        scene_period_s: float | None = SCENE_PERIOD_S,
        pendulum_limit_rad: float | None = None,
        threaded: bool = True,
    ):
        self.path = Path(path)
        self.flush_period_s = float(flush_period_s)
        self.scene_period_s = scene_period_s
        self.pendulum_limit_rad = pendulum_limit_rad
        self.threaded = bool(threaded)
        self.records = 0
        self.last_time_s = 0.0
        self._writer = None
        self._stream = None
        self._finished = False
        self._store = None
        self._own = None
        self._handed = 0  # rows handed to the writer (written, or queued for it)
        self._queue = None
        self._thread = None
        self._error: BaseException | None = None
        self._pending: list[tuple] = []  # (channel, log_time, bytes) written before the next chunk's rows

    # ----------------------------------------------------------------- protocol

    def start(self, context) -> None:
        import mujoco

        from mjbench.io.forces import AppliedForces
        from mjbench.sim.recorder import field_widths
        from mjbench.io.report import scenario_yaml

        scenario, plant, names = context.scenario, context.plant, tuple(context.names)
        self.names = names
        self._plant = plant
        if self.pendulum_limit_rad is None:  # the scenario's safety limit where it has one, else Quanser's 20 deg
            safety = getattr(scenario, "safety", None)
            self.pendulum_limit_rad = float(getattr(safety, "pendulum_limit_rad", PENDULUM_LIMIT_RAD))
        carts = [plant.cart(name) for name in names]
        self._stop_geoms = ContactRule(plant, names).stop_geoms  # the run monitor's end stops
        self._forces = AppliedForces(plant, scenario, names)
        self._scene = _SceneBuilder(plant, names) if self.scene_period_s else None
        period = scenario.control.period_s * context.record_every
        self.record_period_s = period
        self._record_every = context.record_every
        self._scene_every = max(1, int(round(self.scene_period_s / period))) if self.scene_period_s else 0
        self._flush_every = max(1, int(round(self.flush_period_s / period)))

        laws = list(getattr(context, "laws", ()) or ())
        self._laws = laws
        self._law_fields = tuple(getattr(laws[0], "fields", ()) or ()) if laws else ()
        widths = field_widths(laws, len(names)) if laws else [{} for _ in names]
        self._field_keys = law_field_keys(self._law_fields)
        measured = [int(getattr(getattr(law, "context", None), "n_states", 0) or getattr(law, "n_states", 0) or 0)
                    for law in laws] if laws else [0] * len(names)
        chosen = getattr(getattr(scenario, "safety", None), "filter", None)
        self._filtered = chosen is not None and chosen.kind != "none"
        self._agent_keys = agent_keys(names)
        self._with_qpos = not qpos_from_agents(plant, names)
        self._layout = run_layout({self._agent_keys[name]: agent_fields(self._law_fields, widths[k], measured[k],
                                                                        filtered=self._filtered)
                                   for k, name in enumerate(names)}, plant.model, with_qpos=self._with_qpos)

        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._stream = open(self.path, "wb")
        writer = BlockWriter(self._stream)
        self._writer = writer
        writer.start(profile="", library=f"mjbench {__version__}")
        yaml_text = scenario_yaml(scenario)
        layout = [
            {
                "name": name,
                "key": self._agent_keys[name],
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
                "nq": str(plant.model.nq),
                "qpos_from_agents": "false" if self._with_qpos else "true",
                "record_period_s": repr(period),
                "control_period_s": repr(scenario.control.period_s),
                "timestep_s": repr(scenario.physics.timestep_s),
                "duration_s": repr(scenario.duration),
                "pendulum_limit_rad": repr(self.pendulum_limit_rad),
                "design": json.dumps(context.design, default=str),
                "law": str(getattr(context, "law", "thesis")),
                "law_settings": json.dumps(getattr(context, "law_settings", {}), default=str),
                "law_fields": json.dumps([{"name": f.name, "key": self._field_keys[f.name], "unit": f.unit,
                                           "description": f.description, "size": f.size} for f in self._law_fields]),
            },
        )
        writer.add_attachment(0, 0, ATTACHMENT_MJCF, "application/xml", plant.to_xml().encode())
        writer.add_attachment(0, 0, ATTACHMENT_SCENARIO, "application/yaml", yaml_text.encode())
        self._channels = {}
        schema_id = writer.register_schema(RUN_TYPE, "ros2msg", self._layout.schema.encode())
        self._channels[TOPIC_RUN] = writer.register_channel(TOPIC_RUN, "cdr", schema_id)
        for topic, schema in ((TOPIC_EVENTS, EVENT_SCHEMA), (TOPIC_LOG, LOG_SCHEMA)) + (
                ((TOPIC_SCENE, SCENE_SCHEMA),) if self._scene is not None else ()):
            schema_id = writer.register_schema(schema["title"], "jsonschema", json.dumps(schema).encode())
            self._channels[topic] = writer.register_channel(topic, "json", schema_id)
        self._stream.flush()
        if self.threaded:
            self._queue = queue.Queue(maxsize=WRITER_QUEUE)
            self._thread = threading.Thread(target=self._work, name=f"mjbench log {self.path.name}", daemon=True)
            self._thread.start()

    def advance(self, store, *, force: bool = False) -> None:
        """Encode the store's new rows: a chunk per FLUSH_PERIOD_S of rows; ``force``: also the
        rows that do not fill one yet (before an event, at the end)."""
        if self._writer is None or self._finished:
            return
        self._store = store
        available = store.count
        while available - self._handed >= self._flush_every or (force and available > self._handed):
            stop = min(available, self._handed + self._flush_every)
            self._do(self._write_block, store.block(self._handed, stop))
            self._handed = stop

    def record(self, dispatcher, data) -> None:
        """Record one instant from a dispatcher and its MjData (for a plant stepped by hand)."""
        if self._writer is None or self._finished:
            return
        if self._own is None:
            from mjbench.sim.recorder import Recorder

            self._own = Recorder(self._plant, self.names, 0, 1, data, full=True)
        self._own.append(dispatcher, data)
        self.advance(self._own)

    def event(self, event) -> None:
        """An event of the run (``mjbench.adverse.monitors.Event``: found by the run's watch, the
        fault injector or the schedule; :mod:`mjbench.stepping.watch`): logged as given, after
        every record before it. The log detects no events itself."""
        if self._writer is None or self._finished:
            return
        if self._store is not None:
            self.advance(self._store, force=True)
        self._do(self._add_event, float(event.time_s), str(event.kind), str(event.agent), str(event.detail))

    def finish(self, status) -> None:
        if self._writer is None or self._finished:
            return
        # a second Ctrl-C while an interrupted run closes its log is dropped: it is stopping already
        deliver = str(getattr(status, "state", "")) != "interrupted"
        try:
            if self._store is not None and self._error is None:
                self.advance(self._store, force=True)
        finally:
            with _signals_held(deliver=deliver):
                self._finished = True
                if self._thread is None:
                    self._close(status)
                else:
                    self._queue.put((self._close, (status,)))
                    self._thread.join()
                    if self._error is not None:
                        raise self._error

    # ----------------------------------------------------------------- the writer

    def _do(self, operation, *args) -> None:
        """Run a write now (unthreaded) or hand it to the writer thread, in order; an error the
        writer met is raised here, in the run's thread."""
        if self._error is not None:
            raise self._error
        if self._thread is None:
            with _signals_held():
                operation(*args)
        else:
            self._queue.put((operation, args))

    def _work(self) -> None:
        """The writer thread: the operations in the order handed over; after an error only the
        closing one (which closes the file)."""
        while True:
            operation, args = self._queue.get()
            closing = operation == self._close
            if self._error is None or closing:
                try:
                    operation(*args)
                except BaseException as error:  # noqa: BLE001 - raised in the run's thread (_do, finish)
                    if self._error is None:
                        self._error = error
            if closing:
                return

    def _add_event(self, t: float, kind: str, agent: str, detail: str) -> None:
        self._pending += self._event(t, kind, agent, detail, "runner")

    def _close(self, status) -> None:
        """The events left, ``run_end``, the end metadata, the summary and the footer; the file closed."""
        try:
            if self._error is not None:
                return
            t = float(getattr(status, "time_s", self.last_time_s))
            state = str(getattr(status, "state", "unknown"))
            reason = str(getattr(status, "reason", ""))
            end = self._event(max(t, self.last_time_s), "run_end", "",
                              f"{state} at t = {t:.3f} s" + (f": {reason}" if reason else ""), "mcap_sink")
            self._writer.write_chunk(None, [(-1, c, ns, data) for c, ns, data in self._pending + end])
            self._pending = []
            self._writer.add_metadata(
                METADATA_END,
                {"state": state, "time_s": repr(t), "reason": reason, "records": str(self.records),
                 "last_record_time_s": repr(self.last_time_s)},
            )
            self._writer.finish()
        finally:
            self._stream.close()

    # ----------------------------------------------------------------- internals

    def _write_block(self, block) -> None:
        T = len(block)
        if not T:
            return
        time_s = block.time_s
        ns = to_ns_many(time_s)
        friction, cable, scenes = self._replay_rows(block, ns)
        values = {"timestamp": ns, "time_s": time_s, "adaptation_on": block.adaptation_on,
                  "leader.y0_m": block.leader_output_m, "leader.c_m": block.command_m,
                  "plant.qvel": block.qvel, "plant.act": block.act, "plant.ctrl": block.ctrl}
        if self._with_qpos:
            values["plant.qpos"] = block.qpos
        filtered = block.filtered_voltage_v if self._filtered else None
        for k, name in enumerate(self.names):
            prefix = f"agents.{self._agent_keys[name]}."
            values.update({
                prefix + "y_m": block.output_m[:, k], prefix + "y_ref_m": block.reference_output_m[:, k],
                prefix + "theta_rad": block.angle_rad[:, k], prefix + "u_v": block.voltage_v[:, k],
                prefix + "u_commanded_v": block.commanded_voltage_v[:, k], prefix + "x_measured": block.measurements[k],
                prefix + "friction_n": friction[:, k], prefix + "cable_n": cable[:, k],
            })
            if self._filtered:
                values[prefix + "u_filtered_v"] = np.full(T, np.nan) if filtered is None else filtered[:, k]
            law_values = block.fields[k] if block.fields else {}
            for f in self._law_fields:
                value = law_values.get(f.name)
                values[prefix + self._field_keys[f.name]] = np.nan if value is None else value
        payload = self._layout.encode(T, values)
        extras = [(-1, c, t, data) for c, t, data in self._pending]
        self._pending = []
        for r, scene in enumerate(scenes):
            if scene is not None:
                extras.append((r, self._channels[TOPIC_SCENE], int(ns[r]), scene))
        self._writer.write_chunk(FixedRows([self._channels[TOPIC_RUN]], [payload], ns), extras)
        self.records += T
        self.last_time_s = float(time_s[-1])

    def _replay_rows(self, block, ns):
        """Per row: the friction and cable forces (T, N) and the scene message (or None), from the
        rest of that step's mj_forward (:mod:`mjbench.io.forces`)."""
        T = len(block)
        first = self.records
        scene_rows = [r for r in range(T) if (first + r) % self._scene_every == 0] if self._scene is not None else []
        want = np.zeros(T, dtype=bool)
        want[scene_rows] = True
        replayed = self._forces.replay_rows(block.physics_state, want)
        scenes = [None] * T
        if scene_rows:
            stamps, floats = self._scene.values_matrix(ns[scene_rows], replayed.xpos[scene_rows],
                                                       replayed.xquat[scene_rows], block.leader_output_m[scene_rows])
            for r, message in zip(scene_rows, self._scene.encode_matrix(stamps, floats)):
                scenes[r] = message
        return replayed.friction, replayed.cable, scenes

    def _event(self, t: float, kind: str, agent: str, detail: str, source: str) -> list:
        """The ``/events`` and ``/log`` messages of an event: [(channel, log_time, bytes)]."""
        ts = stamp(t)
        ns = max(0, to_ns(t))
        level = _LOG_LEVELS.get(kind, 2 if kind.endswith("_cleared") else 3)
        text = f"{kind} {agent}: {detail}".replace("  ", " ") if agent else f"{kind}: {detail}"
        return [
            (self._channels[TOPIC_EVENTS], ns,
             _dumps({"timestamp": ts, "time_s": t, "kind": kind, "agent": agent, "detail": detail, "source": source})),
            (self._channels[TOPIC_LOG], ns,
             _dumps({"timestamp": ts, "level": level, "message": text, "name": "mjbench", "file": "", "line": 0})),
        ]


__all__ = [
    "McapSink",
    "PENDULUM_LIMIT_DEG",
    "PENDULUM_LIMIT_RAD",
    "FLUSH_PERIOD_S",
    "SCENE_PERIOD_S",
    "agent_topic",
    "agent_fields",
    "agent_keys",
    "law_field_keys",
    "run_layout",
    "to_ns",
    "stamp",
]
