"""Read a run log (``run.mcap``, :mod:`mjbench.io.mcap_log`) back: time series, scenario, MJCF, states.

The log alone is enough: nothing is re-simulated. The file is read record by record with
MCAP's streaming reader, so a log whose writer was killed (no summary, no footer, maybe a
cut last record) still gives everything up to its last complete chunk; ``finalized`` says
whether the summary and footer are there, ``end`` how the run ended (None when it never
got to say, i.e. it was killed).
"""

from __future__ import annotations

import json
import math
import struct
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mjbench.errors import MjbenchInputError
from mjbench.io.mcap_log import (
    ATTACHMENT_MJCF,
    ATTACHMENT_SCENARIO,
    METADATA_END,
    METADATA_RUN,
    TOPIC_EVENTS,
    TOPIC_LEADER,
    TOPIC_RUN,
    TOPIC_STATE,
    agent_topic,
)
from mjbench.sim.metrics import TimeSeries, compute_metrics


@dataclass(frozen=True)
class PlantStates:
    """MuJoCo states at the record instants: time (T,), qpos (T, nq), qvel (T, nv), act (T, na), ctrl (T, nu)."""

    time_s: np.ndarray
    qpos: np.ndarray
    qvel: np.ndarray
    act: np.ndarray
    ctrl: np.ndarray

    def index_at(self, t: float) -> int:
        """The record instant nearest to ``t``."""
        k = int(np.searchsorted(self.time_s, t))
        if k <= 0:
            return 0
        if k >= self.time_s.size:
            return self.time_s.size - 1
        return k if self.time_s[k] - t < t - self.time_s[k - 1] else k - 1


@dataclass
class LoggedRun:
    """Everything a run log holds.

    Attributes:
        path: the log file.
        metadata: the ``mjbench.run`` metadata (scenario YAML, seed, versions, agents, ...).
        end: the ``mjbench.end`` metadata ({state, time_s, reason, ...}) or None (killed).
        finalized: whether the summary and footer were written.
        truncated: whether the file ends in the middle of a record (the writer was killed).
        mjcf: the compiled plant (``plant.xml`` attachment).
        scenario_yaml: the scenario as run.
        series: the recorded signals, as the in-memory recorder keeps them.
        states: the plant states (qpos, qvel, act, ctrl) at the record instants.
        leader: {"time_s", "y0_m", "c_m"} arrays.
        agent_signals: per agent, every field of its messages as an array (``friction_n``, ``W_hat``, ...).
        events: the ``/events`` messages, in order.
    """

    path: Path
    metadata: dict
    end: dict | None
    finalized: bool
    truncated: bool
    mjcf: str
    scenario_yaml: str
    series: TimeSeries
    states: PlantStates
    leader: dict
    agent_signals: dict
    events: list = field(default_factory=list)

    @property
    def agents(self) -> list[dict]:
        return json.loads(self.metadata["agents"])

    @property
    def last_time_s(self) -> float:
        return float(self.series.time_s[-1]) if self.series.time_s.size else 0.0

    def scenario(self):
        """The scenario as run (validated again, so it is the very object ``mjbench run`` built)."""
        from mjbench.scenario import load_scenario_text

        return load_scenario_text(self.scenario_yaml, source=f"{self.path} (scenario metadata)")

    def w_max(self) -> dict:
        return {name: float(values["W_max"][0]) if len(values.get("W_max", ())) else math.nan
                for name, values in self.agent_signals.items()}

    def analysis_window(self) -> tuple[float, float]:
        """The scenario's analysis window, cut at the last record when the run did not complete
        (as the runner does)."""
        import yaml

        document = yaml.safe_load(self.scenario_yaml)
        analysis = document.get("analysis", {}) or {}
        t0 = float(analysis.get("window_start_s", 10.0))
        t1 = analysis.get("window_end_s")
        t1 = float(document.get("duration")) if t1 is None else float(t1)
        completed = isinstance(self.end, dict) and self.end.get("state") == "completed"
        if not completed:
            t1 = min(t1, self.last_time_s)
        return (t0, t1) if t1 > t0 else (0.0, t1)

    def metrics(self) -> dict:
        try:
            limit = self.scenario().platform.motor.voltage_limit_v
        except Exception:  # a log from another mjbench version
            limit = 10.0
        return compute_metrics(self.series, self.analysis_window(), limit)

    def ended(self) -> str:
        """How the run ended, in words."""
        if self.end is not None:
            text = f"{self.end.get('state', '?')} at t = {float(self.end.get('time_s', 'nan')):.3f} s"
            reason = self.end.get("reason")
            return text + (f" ({reason})" if reason else "")
        return (
            f"not finalized (the writer was killed): readable up to t = {self.last_time_s:.3f} s"
            + (", last record cut" if self.truncated else "")
        )


def _read_records(path: Path):
    """(records, truncated): every complete record, chunk contents expanded, in file order."""
    from mcap.exceptions import McapError
    from mcap.stream_reader import StreamReader

    records = []
    truncated = False
    with open(path, "rb") as stream:
        reader = StreamReader(stream, skip_magic=False)
        try:
            for record in reader.records:
                records.append(record)
        except (McapError, struct.error, EOFError, ValueError) as error:
            if not records:
                raise MjbenchInputError(f"{path}: not an MCAP file ({type(error).__name__}: {error})") from None
            truncated = True
        except Exception as error:  # a cut zstd chunk and the like
            if not records:
                raise MjbenchInputError(f"{path}: not an MCAP file ({type(error).__name__}: {error})") from None
            truncated = True
    return records, truncated


def _nan_if_none(value):
    return math.nan if value is None else value


def _decode_json(items: list) -> dict:
    """JSON messages (schema version 1) -> {key: list of values}."""
    decoded = [json.loads(data) for data in items]
    keys = decoded[0].keys() if decoded else ()
    return {key: [m[key] for m in decoded] for key in keys if key != "timestamp"}


def _decode_cdr(items: list, schema) -> dict:
    """Fixed-layout CDR messages (:mod:`mjbench.io.cdr`) -> {key: column}."""
    from mjbench.io.cdr import layout_from_schema

    if not items:
        return {}
    layout = layout_from_schema(schema.name, schema.data.decode(), items[0])
    if any(len(data) != layout.size for data in items):
        raise MjbenchInputError(f"channel of {schema.name}: messages of different sizes (not an mjbench log?)")
    columns = layout.decode(b"".join(items))
    columns.pop("timestamp", None)
    return columns


def _column(values) -> np.ndarray:
    if isinstance(values, np.ndarray):
        return values.astype(float) if values.dtype == bool else values
    return np.array([_nan_if_none(v) if not isinstance(v, list) else [_nan_if_none(x) for x in v] for v in values],
                    dtype=float)


def _per_channel(messages: dict, by_topic: dict, schemas: dict, names, key_to_field: dict):
    """Schema versions 1 and 2: /agents/NAME, /leader and /plant/state -> (agent signals,
    leader, plant states, the record instants every channel reached)."""
    wanted = {agent_topic(n) for n in names} | {TOPIC_LEADER, TOPIC_STATE}  # not /scene, /log
    decoded = {}
    for topic in wanted:
        items = messages.get(topic, [])
        channel = by_topic.get(topic)
        if channel is not None and channel.message_encoding == "cdr":
            decoded[topic] = _decode_cdr(items, schemas[channel.schema_id])
        else:
            decoded[topic] = _decode_json(items)
    # one message per channel per record instant; keep the instants every channel reached
    count = min([len(decoded[agent_topic(n)].get("time_s", ())) for n in names]
                + [len(decoded[TOPIC_LEADER].get("time_s", ())), len(decoded[TOPIC_STATE].get("time_s", ()))])
    agent_signals = {}
    for name in names:
        columns = decoded[agent_topic(name)]
        agent_signals[name] = {key_to_field.get(key, key): _column(values)[:count] for key, values in columns.items()}
    leader = {key: _column(values)[:count] for key, values in decoded[TOPIC_LEADER].items()}
    states = {key: _column(values)[:count] for key, values in decoded[TOPIC_STATE].items()}
    return agent_signals, leader, states, count


def _split_run(columns: dict, layout: list, run: dict, key_to_field: dict):
    """Schema version 3: the /run columns -> (agent signals, leader, plant states, records), as
    the per-channel logs gave them: each agent's signals with its ``time_s``, ``adaptation_on``,
    e_m = y - y0 and y~ = y - y_r (computed here, the same float64 operations as before) and
    its law's fields under their own names; the plant's qpos from the agents' y_m and
    theta_rad where the log says they hold it."""
    count = len(columns.get("time_s", ()))
    time_s = columns.get("time_s", np.zeros(0))
    y0 = columns.get("leader.y0_m", np.zeros(0))
    adaptation = columns.get("adaptation_on", np.zeros(0, dtype=bool))
    agent_signals = {}
    for entry in layout:
        prefix = f"agents.{entry.get('key', entry['name'])}."
        own = {key[len(prefix):]: values for key, values in columns.items() if key.startswith(prefix)}
        signals = {"time_s": time_s}
        for key, values in own.items():
            signals[key_to_field.get(key, key)] = _column(values)
        if "y_m" in signals:
            signals["e_m"] = signals["y_m"] - y0
            signals["y_tilde_m"] = signals["y_m"] - signals.get("y_ref_m", np.full(count, np.nan))
        signals["adaptation_on"] = _column(adaptation)
        agent_signals[entry["name"]] = signals
    leader = {"time_s": time_s, "y0_m": y0, "c_m": columns.get("leader.c_m", np.zeros(0))}
    states = {"time_s": time_s}
    for key in ("qpos", "qvel", "act", "ctrl"):
        if f"plant.{key}" in columns:
            states[key] = columns[f"plant.{key}"]
    if "qpos" not in states and run.get("qpos_from_agents") == "true":
        qpos = np.zeros((count, int(run.get("nq", 0))))
        for entry in layout:
            signals = agent_signals[entry["name"]]
            qpos[:, int(entry["slide_qpos"])] = signals["y_m"]
            if entry.get("hinge_qpos") is not None:
                qpos[:, int(entry["hinge_qpos"])] = signals["theta_rad"]
        states["qpos"] = qpos
    return agent_signals, leader, states, count


def read_log(path) -> LoggedRun:
    """Read ``run.mcap`` (see the module docstring); raises MjbenchInputError if it is not a run log."""
    from mcap.records import Attachment, Channel, Footer, Message, Metadata, Schema

    path = Path(path)
    if path.is_dir():
        path = path / "run.mcap"
    if not path.is_file():
        raise MjbenchInputError(f"{path}: no such log (give a run folder or its run.mcap)")
    records, truncated = _read_records(path)
    channels: dict[int, Channel] = {}
    schemas: dict[int, Schema] = {}
    messages: dict[str, list] = {}
    metadata: dict[str, dict] = {}
    attachments: dict[str, bytes] = {}
    finalized = False
    for record in records:
        if isinstance(record, Message):
            channel = channels.get(record.channel_id)
            if channel is not None:
                messages.setdefault(channel.topic, []).append(record.data)
        elif isinstance(record, Channel):
            channels[record.id] = record
        elif isinstance(record, Schema):
            schemas[record.id] = record
        elif isinstance(record, Metadata):
            metadata[record.name] = dict(record.metadata)
        elif isinstance(record, Attachment):
            attachments[record.name] = bytes(record.data)
        elif isinstance(record, Footer):
            finalized = True
    if METADATA_RUN not in metadata:
        raise MjbenchInputError(f"{path}: an MCAP file, but not an mjbench run log (no {METADATA_RUN} metadata)")
    run = metadata[METADATA_RUN]
    layout = json.loads(run["agents"])
    names = tuple(entry["name"] for entry in layout)
    law_fields = json.loads(run.get("law_fields", "[]"))
    key_to_field = {f.get("key", f["name"]): f["name"] for f in law_fields}

    by_topic = {channel.topic: channel for channel in channels.values()}
    events = [{k: v for k, v in json.loads(data).items() if k != "timestamp"} for data in messages.get(TOPIC_EVENTS, [])]
    if TOPIC_RUN in by_topic:  # schema version 3: one /run message per record instant
        channel = by_topic[TOPIC_RUN]
        agent_signals, leader, states, count = _split_run(
            _decode_cdr(messages.get(TOPIC_RUN, []), schemas[channel.schema_id]), layout, run, key_to_field)
    else:
        agent_signals, leader, states, count = _per_channel(messages, by_topic, schemas, names, key_to_field)
    time_s = leader.get("time_s", np.zeros(0))
    n = len(names)

    def column(key: str) -> np.ndarray:
        if not count:
            return np.zeros((0, n))
        if any(key not in agent_signals[name] for name in names):  # a law without this signal
            return np.full((count, n), np.nan)
        return np.stack([agent_signals[name][key] for name in names], axis=1)

    fields, field_units = {}, {}
    for name in names:
        for f in law_fields:
            if f["name"] in agent_signals[name]:
                fields[f"{name}/{f['name']}"] = agent_signals[name][f["name"]]
                field_units[f"{name}/{f['name']}"] = f["unit"]

    series = TimeSeries(
        time_s=time_s,
        agents=names,
        output_m=column("y_m"),
        reference_output_m=column("y_ref_m"),
        leader_output_m=leader.get("y0_m", np.zeros(0)),
        command_m=leader.get("c_m", np.zeros(0)),
        angle_rad=column("theta_rad"),
        voltage_v=column("u_v"),
        weight_norm=column("W_hat_norm"),
        adaptation_on=agent_signals[names[0]]["adaptation_on"].astype(bool) if count else np.zeros(0, dtype=bool),
        fields=fields,
        field_units=field_units,
        law=run.get("law", "thesis"),
    )

    def state_array(key: str) -> np.ndarray:
        return np.asarray(states.get(key, np.zeros((count, 0))), dtype=float).reshape(count, -1)

    plant_states = PlantStates(
        time_s=states.get("time_s", np.zeros(0)),
        qpos=state_array("qpos"),
        qvel=state_array("qvel"),
        act=state_array("act"),
        ctrl=state_array("ctrl"),
    )
    if ATTACHMENT_MJCF not in attachments:
        raise MjbenchInputError(f"{path}: the log has no {ATTACHMENT_MJCF} attachment")
    return LoggedRun(
        path=path,
        metadata=run,
        end=metadata.get(METADATA_END),
        finalized=finalized,
        truncated=truncated,
        mjcf=attachments[ATTACHMENT_MJCF].decode(),
        scenario_yaml=attachments[ATTACHMENT_SCENARIO].decode() if ATTACHMENT_SCENARIO in attachments else run["scenario_yaml"],
        series=series,
        states=plant_states,
        leader={"time_s": time_s, "y0_m": series.leader_output_m, "c_m": series.command_m},
        agent_signals=agent_signals,
        events=events,
    )


__all__ = ["LoggedRun", "PlantStates", "read_log"]
