"""The run log's fast path against independent computations and against mjbench before it.

* The compiled kernel's full log rows hold exactly what the Python recorder records from the
  dispatcher and MjData (every law kind the kernel implements).
* The friction and cable forces computed afterwards from a row's recorded state equal those
  evaluated on the live MjData at that instant (the old way), bit for bit.
* The 3-D scene's JSON template gives the bytes the dictionary path gives; a NaN becomes null.
* The fixed-layout CDR messages decode with ``mcap_ros2`` (hypothesis: any field mix).
* The chunk writer's files read with ``mcap``'s indexed and streaming readers, messages in
  order, message indexes pointing at the right records.
* Three runs give the events, the figures and the logged signals that mjbench gave before the
  binary log (tests/data/before_issue11.json); the numbers themselves were compared bit for bit
  until issue 13 fixed the order of the controllers' products, which moved them by round-off.
* A log written by that older mjbench (JSON messages) still replays.
"""

from __future__ import annotations

import io
import json
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader
from mcap.records import Message, MessageIndex
from mcap.stream_reader import StreamReader
from mcap_ros2._dynamic import generate_dynamic

from mjbench.scenario.parts import communication_graph, plant_parts
from mjbench.io.cdr import Field, MessageLayout, msg_field_name
from mjbench.io.forces import AppliedForces
from mjbench.io.mcap_log import _dumps, _SceneBuilder, to_ns, to_ns_many
from mjbench.io.mcap_writer import BlockWriter, FixedRows
from mjbench.io.replay import read_log
from mjbench.laws.build import make_laws
from mjbench.platform.builder import build_plant
from mjbench.scenario import load_scenario
from mjbench import runner
from mjbench.sim.callbacks import control_callback
from mjbench.sim.dispatcher import AdaptationSchedule
from mjbench.sim.recorder import Recorder

REPO = Path(__file__).resolve().parents[1]
DATA = REPO / "tests" / "data"
SHORT = ["duration=3", "analysis.window_start_s=0.5", "adaptation.switch_time_s=1"]


def _stepped(law: str, seconds: float = 3.0, *, extra=()):
    """A fast-dispatcher run with the kernel's full log and a Python Recorder(full=True) on the
    same ticks; returns (kernel store, recorder, plant, live forces at each record)."""
    scenario = load_scenario(REPO / "scenarios" / "paper.yaml", [*SHORT, f"duration={seconds}", f"controller.law={law}", *extra])
    plant, graph = build_plant(plant_parts(scenario)), communication_graph(scenario)
    schedule = AdaptationSchedule(scenario.adaptation.mode, scenario.adaptation.switch_time_s)
    dispatcher = runner.make_dispatcher(scenario, plant, graph, make_laws(scenario, None), schedule)
    if not hasattr(dispatcher, "attach_log"):
        pytest.skip("the compiled controller is not available here")
    data = plant.make_data()
    dispatcher.start(data)
    n_steps, every = int(round(seconds / scenario.physics.timestep_s)), 10
    dispatcher.attach_log(n_steps // every + 1, every, full=True)
    recorder = Recorder(plant, dispatcher.names, n_steps, every, data, full=True)
    forces = AppliedForces(plant, scenario, dispatcher.names)
    live = []

    def on_tick(d):
        recorder(d)
        live.append(forces.evaluate(data))  # the old sink's way: a copy of the live data, forwarded

    dispatcher.on_tick = on_tick
    with control_callback(dispatcher):
        mujoco.mj_step(plant.model, data, n_steps)
    return dispatcher.records(), recorder, plant, scenario, live


@pytest.mark.parametrize("law", ["thesis", "consensus", "friction_comp", "lqr_centralized"])
def test_the_kernels_full_rows_are_what_the_python_recorder_records(law):
    kernel, recorder, *_ = _stepped(law)
    assert kernel.count == recorder.count == 300
    a, b = kernel.block(0, kernel.count), recorder.block(0, recorder.count)
    for name in ("time_s", "leader_output_m", "command_m", "adaptation_on", "output_m", "reference_output_m", "angle_rad",
                 "voltage_v", "commanded_voltage_v", "weight_norm", "physics_state"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    for ours, theirs in zip(a.measurements, b.measurements):
        np.testing.assert_array_equal(ours, theirs)
    for ours, theirs in zip(a.fields, b.fields):
        assert ours.keys() == theirs.keys()
        for key in ours:
            np.testing.assert_array_equal(np.asarray(ours[key]).reshape(theirs[key].shape), theirs[key], err_msg=key)
    if law == "thesis":  # the switch at 1 s is in the rows
        assert a.adaptation_on.any() and not a.adaptation_on.all()
    np.testing.assert_array_equal(a.qpos, b.qpos)
    np.testing.assert_array_equal(a.ctrl[:, 0], a.voltage_v[:, 0])  # agent1's actuator is ctrl[0]
    # the series with the laws' fields is the Recorder's
    s1, s2 = kernel.series(), recorder.series()
    assert s1.fields.keys() == s2.fields.keys()
    for key in s1.fields:
        np.testing.assert_array_equal(s1.fields[key], s2.fields[key], err_msg=key)


def test_forces_from_the_recorded_state_equal_those_of_the_live_data():
    kernel, _, plant, scenario, live = _stepped("thesis", 4.0)
    block = kernel.block(0, kernel.count)
    friction, cable = AppliedForces(plant, scenario, kernel.names).evaluate_rows(block.physics_state)
    np.testing.assert_array_equal(friction, np.array([f for f, _ in live]))
    np.testing.assert_array_equal(cable, np.array([c for _, c in live]))
    assert np.abs(friction).max() > 0.5 and np.abs(cable).max() > 0.05  # not a vacuous comparison of zeros


def test_the_scene_template_gives_the_dictionary_paths_bytes():
    scenario = load_scenario(REPO / "scenarios" / "paper.yaml")
    plant = build_plant(plant_parts(scenario))
    data = plant.make_data()
    data.qpos[:] = np.random.default_rng(3).normal(size=plant.model.nq) * 0.1
    mujoco.mj_forward(plant.model, data)
    scene = _SceneBuilder(plant, tuple(c.name for c in plant.carts))
    rows = [scene.values(t, data, y0) for t, y0 in ((0.0, 0.0), (1.25, 0.3), (123.456, -0.05))]
    rows[2][5] = float("nan")
    encoded = scene.encode_many(rows)
    for row, message in zip(rows, encoded):
        assert message == _dumps(scene.build(row))
        json.loads(message)
    assert b"null" in encoded[2] and b"null" not in encoded[1]
    # many scenes at once from the recorded poses (the sink's path): the same bytes
    datas = []
    for seed in range(4):
        other = plant.make_data()
        other.qpos[:] = data.qpos
        other.qpos[plant.cart("agent1").slide_qpos] += 0.01 * seed  # one cart moves, the rest stays
        mujoco.mj_forward(plant.model, other)
        datas.append(other)
    xpos = np.array([d.geom_xpos for d in datas])
    xquat = np.zeros((len(datas), plant.model.ngeom, 4))
    for r, d in enumerate(datas):
        for g in range(plant.model.ngeom):
            mujoco.mju_mat2Quat(xquat[r, g], d.geom_xmat[g])
    times, y0 = np.array([0.0, 0.05, 0.1, 7.3]), np.array([0.0, 0.1, 0.1, 0.2])
    stamps, floats = scene.values_matrix(to_ns_many(times), xpos, xquat, y0)
    for r, message in enumerate(scene.encode_matrix(stamps, floats)):
        assert message == _dumps(scene.message(times[r], datas[r], y0[r]))
    assert scene.encode_matrix(stamps[:1], floats[:1])[0] == _dumps(scene.message(times[0], datas[0], y0[0]))


_KINDS = st.sampled_from(["time", "float64", "bool", "float64[]"])


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(_KINDS, st.integers(0, 5)), min_size=1, max_size=8), st.integers(1, 4), st.integers(0, 2**31))
def test_fixed_cdr_layouts_decode_with_mcap_ros2(kinds, rows, seed):
    rng = np.random.default_rng(seed)
    fields = [Field(f"f_{k}", kind, length if kind == "float64[]" else 0) for k, (kind, length) in enumerate(kinds)]
    layout = MessageLayout("t_msgs/msg/M", fields)
    values = {}
    for f in fields:
        if f.kind == "time":
            values[f.name] = rng.integers(0, 10**12, size=rows)
        elif f.kind == "float64":
            values[f.name] = rng.normal(size=rows)
        elif f.kind == "bool":
            values[f.name] = rng.integers(0, 2, size=rows).astype(bool)
        else:
            values[f.name] = rng.normal(size=(rows, f.length))
    data = layout.encode(rows, values).tobytes()
    decode = generate_dynamic("t_msgs/msg/M", layout.schema)["t_msgs/msg/M"]
    ours = layout.decode(data)
    for r in range(rows):
        message = decode(data[r * layout.size : (r + 1) * layout.size])
        for f in fields:
            got = getattr(message, f.name)
            if f.kind == "time":
                assert got.sec * 10**9 + got.nanosec == values[f.name][r] == ours[f.name][r]
            elif f.kind == "float64[]":
                assert list(got) == list(values[f.name][r]) == list(ours[f.name][r])
            else:
                assert got == values[f.name][r] == ours[f.name][r]


def test_log_times_of_many_rows_are_those_of_one_at_a_time():
    times = np.array([0.0, 0.001, 0.30000000000000004, 1.25, 499.99, 2.5e-10, 1.5e-9, -1e-12])
    assert to_ns_many(times).tolist() == [max(0, to_ns(t)) for t in times]


def test_msg_field_names_are_ros2_names():
    assert msg_field_name("W_hat") == "w_hat" and msg_field_name("W_hat_norm") == "w_hat_norm"
    assert msg_field_name("2x") == "f_2x" and msg_field_name("a__b_") == "a_b" and msg_field_name("r_m") == "r_m"


def test_the_chunk_writer_writes_what_mcap_readers_read_in_order():
    stream = io.BytesIO()
    writer = BlockWriter(stream)
    writer.start(library="test")
    layout = MessageLayout("t_msgs/msg/A", [Field("timestamp", "time"), Field("x", "float64"), Field("v", "float64[]", 2)])
    schema = writer.register_schema(layout.type_name, "ros2msg", layout.schema.encode())
    first, second = writer.register_channel("/a", "cdr", schema), writer.register_channel("/b", "cdr", schema)
    events = writer.register_channel("/e", "json", writer.register_schema("E", "jsonschema", b"{}"))
    expected = []  # (channel, log_time, payload) in file order
    for chunk in range(3):
        t = (np.arange(chunk * 10, chunk * 10 + 10) * 10_000_000).astype(np.int64)
        a = layout.encode(10, {"timestamp": t, "x": t / 1e9, "v": np.ones((10, 2)) * chunk})
        b = layout.encode(10, {"timestamp": t, "x": -t / 1e9})
        extras = [(4, events, int(t[4]), b'{"after": 4}'), (-1, events, int(t[0]), b'{"first": 1}'), (9, events, int(t[9]), b"{}")]
        for row in range(-1, 10):
            if row >= 0:
                expected += [(first, int(t[row]), a[row].tobytes()), (second, int(t[row]), b[row].tobytes())]
            expected += [(channel, time, data) for after, channel, time, data in extras if after == row]
        writer.write_chunk(FixedRows([first, second], [a, b], t), extras)
    writer.finish()
    data = stream.getvalue()
    streamed = [(m.channel_id, m.log_time, m.data) for m in StreamReader(io.BytesIO(data)).records if isinstance(m, Message)]
    assert streamed == expected
    reader = make_reader(io.BytesIO(data))
    summary = reader.get_summary()
    assert summary.statistics.message_count == len(expected) == 69 and len(summary.chunk_indexes) == 3
    assert dict(summary.statistics.channel_message_counts) == {first: 30, second: 30, events: 9}
    indexed = [(c.id, m.log_time, m.data) for _, c, m in reader.iter_messages(log_time_order=False)]
    assert indexed == expected
    import inspect

    since = "starting_at" if "starting_at" in inspect.signature(reader.iter_messages).parameters else "start_time"
    late = [m.log_time for _, _, m in reader.iter_messages(topics=["/a"], **{since: 150_000_000})]
    assert late == list(range(150_000_000, 300_000_000, 10_000_000))
    # every message index entry points at a message record of its channel and time in its chunk
    import zstandard

    records = list(StreamReader(io.BytesIO(data), emit_chunks=True).records)
    kinds = [type(r).__name__ for r in records]
    checked = 0
    for k, index in enumerate(summary.chunk_indexes):
        chunk = data[index.chunk_start_offset : index.chunk_start_offset + index.chunk_length]
        body = zstandard.ZstdDecompressor().decompress(chunk[-index.compressed_size :], max_output_size=index.uncompressed_size)
        start = [i for i, kind in enumerate(kinds) if kind == "Chunk"][k]
        following = []
        for record in records[start + 1 :]:
            if not isinstance(record, MessageIndex):
                break
            following.append(record)
        assert {i.channel_id for i in following} == set(index.message_index_offsets) == {first, second, events}
        for message_index in following:
            for log_time, offset in message_index.records:
                assert body[offset] == 0x05  # a Message record starts there
                assert int.from_bytes(body[offset + 9 : offset + 11], "little") == message_index.channel_id
                assert int.from_bytes(body[offset + 15 : offset + 23], "little") == log_time
                checked += 1
    assert checked == len(expected)


def _by_time(events: list[dict]) -> list[tuple]:
    """(time, kind, agent, detail) of each event, in time order (ties by kind and agent)."""
    return sorted((e["time_s"], e["kind"], e["agent"], e["detail"]) for e in events)


BEFORE = json.loads((DATA / "before_issue11.json").read_text())
# the reference runs were made with the velocity filter that was the default then (issue 12 made
# Quanser's second-order 10 Hz filter the default): the comparison pins it
BEFORE_FILTER = ["--set", "sensors.velocity_filter_order=1", "--set", "sensors.velocity_filter_cutoff_hz=50"]


@pytest.mark.parametrize("name", sorted(BEFORE["runs"]))
def test_a_run_gives_what_mjbench_gave_before_the_binary_log(name, tmp_path):
    run = BEFORE["runs"][name]
    out = tmp_path / name
    done = subprocess.run([sys.executable, "-m", "mjbench.cli", "run", *run["args"], *BEFORE_FILTER, "--out", str(out)], cwd=REPO,
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    log = read_log(out / "run.mcap")
    # the same events at the same times (issue 22: the log no longer detects events itself: it
    # writes the run's own, so their order in the file and their ``source`` changed)
    assert _by_time(log.events) == _by_time(run["events"])
    metrics_events = json.loads((out / "metrics.json").read_text())["events"]
    assert _by_time([e for e in log.events if e["kind"] != "run_end"]) == _by_time(metrics_events)
    assert sorted(p.name for p in (out / "figures").glob("*.png")) == run["figures"]
    # The numbers (metrics and per-signal digests, MuJoCo 4.0.1) are not compared any more: issue 13
    # fixed the order of the controllers' products (mjbench/control/ordered.py), which moved every
    # trajectory by round-off (the /scene poses with it); tests/golden and the reference-vs-kernel
    # tests cover the numbers.
    metrics = json.loads((out / "metrics.json").read_text())
    assert set(metrics["agents"]) == set(run["metrics"]["agents"])
    assert json.loads(json.dumps(log.metrics(), default=str))["agents"] == metrics["agents"]
    assert set(run["digests"]) == {f"{a}/{k}" for a, s in log.agent_signals.items() for k in s} | {
        f"state/{k}" for k in ("qpos", "qvel", "act", "ctrl", "time_s")}
    assert (out / "run.mcap").stat().st_size < run["log_bytes"]


def test_a_log_written_by_the_json_mjbench_still_replays(tmp_path):
    log = read_log(DATA / "v1_log" / "run.mcap")
    assert log.metadata["schema_version"] == "1" and log.finalized and log.end["state"] == "completed"
    stored = json.loads((DATA / "v1_log" / "metrics.json").read_text())
    assert log.metrics()["agents"] == stored["agents"]
    with np.load(DATA / "v1_log" / "timeseries.npz") as series:
        np.testing.assert_array_equal(log.series.output_m, series["output_m"])
        np.testing.assert_array_equal(log.series.weight_norm, series["weight_norm"])
    assert log.states.qpos.shape == (150, 5) and [e["kind"] for e in log.events] == ["adaptation_on", "run_end"]


def test_a_log_of_schema_version_2_still_replays_and_gets_a_layout(tmp_path):
    """tests/data/v2_log: 1.5 s of the paper scenario written by mjbench at commit b2eb700 (one
    channel per agent, /leader, /plant/state); read back as before issue 24."""
    from mjbench.io.foxglove_layout import log_fields, run_layout

    folder = DATA / "v2_log"
    log = read_log(folder / "run.mcap")
    assert log.metadata["schema_version"] == "2" and log.finalized and log.end["state"] == "completed"
    stored = json.loads((folder / "metrics.json").read_text())
    assert log.metrics()["agents"] == stored["agents"]
    with np.load(folder / "timeseries.npz") as series:
        for name in ("time_s", "output_m", "reference_output_m", "angle_rad", "voltage_v", "weight_norm"):
            np.testing.assert_array_equal(getattr(log.series, name), series[name], err_msg=name)
    assert log.states.qpos.shape == (150, 5)
    np.testing.assert_array_equal(log.agent_signals["agent1"]["e_m"],
                                  log.agent_signals["agent1"]["y_m"] - log.series.leader_output_m)
    layout = run_layout(log_fields(folder / "run.mcap"))
    paths = [p["value"] for p in layout["configById"]["Plot!agent1"]["paths"]]
    assert paths == ["/agents/agent1.y_m", "/agents/agent1.y_ref_m", "/leader.y0_m"]


def test_the_compiled_forward_pass_gives_what_the_python_one_gives_contacts_included():
    kernel, _, plant, scenario, _ = _stepped("thesis", 2.0)
    block = kernel.block(0, kernel.count)
    states = block.physics_state.copy()
    cart = plant.cart("agent1")
    states[50:80, 1 + cart.slide_qpos] = -0.2  # into the left stop: contacts on those rows
    states[120:140, 1 + plant.cart("agent2").slide_qpos] = -0.05  # agent2 close behind agent1's start
    want = np.zeros(len(states), dtype=bool)
    want[::7] = True
    forces = AppliedForces(plant, scenario, kernel.names)
    compiled = forces.replay_rows(states, want)
    python = AppliedForces(plant, scenario, kernel.names).replay_rows(states, want, compiled=False)
    np.testing.assert_array_equal(compiled.friction, python.friction)
    np.testing.assert_array_equal(compiled.cable, python.cable)
    np.testing.assert_array_equal(compiled.ncon, python.ncon)
    assert compiled.ncon[50:80].min() > 0 and compiled.ncon[:40].max() == 0
    for a, b in zip(compiled.pairs, python.pairs):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(compiled.xpos[want], python.xpos[want])
    np.testing.assert_array_equal(compiled.xquat[want], python.xquat[want])
