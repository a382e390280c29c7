"""The run log (run.mcap): contents, reading it back alone, and surviving Ctrl-C, SIGTERM and SIGKILL.

The interruption tests send real signals to a real ``python -m mjbench.cli run`` process on
the full 500 s paper scenario and read what it left on disk.
"""

from __future__ import annotations

import json
import math
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import mujoco
import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory

from mjbench.io.mcap_log import TOPIC_EVENTS, TOPIC_RUN, TOPIC_SCENE
from mjbench.io.replay import read_log
from mjbench.platform.builder import build_plant
from mjbench.scenario import load_scenario, load_scenario_text
from mjbench.scenario.parts import plant_parts

SHORT = ["--set", "duration=5", "--set", "analysis.window_start_s=1"]
NAMES = ("agent1", "agent2", "agent3")


def _cli(*args, cwd, **kw):
    return subprocess.run([sys.executable, "-m", "mjbench.cli", *args], cwd=cwd, capture_output=True, text=True, **kw)


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    repo = Path(__file__).resolve().parents[1]
    out = tmp_path_factory.mktemp("log") / "run"
    result = _cli("run", "scenarios/paper.yaml", "--out", str(out), *SHORT, cwd=repo)
    assert result.returncode == 0, result.stderr
    return out


def _decoded(path: Path, topics=None) -> dict:
    """Every message of the log decoded by readers that are not mjbench's: ``mcap_ros2``'s CDR
    decoder for the ros2msg channels, ``json`` for the JSON ones. {topic: [(log_time, publish_time, message)]}."""
    out: dict = {}
    decoders: dict = {}
    with open(path, "rb") as stream:
        reader = make_reader(stream)
        for schema, channel, message in reader.iter_messages(topics=topics):
            if channel.message_encoding == "cdr":
                assert schema.encoding == "ros2msg"
                if schema.id not in decoders:
                    decoders[schema.id] = DecoderFactory().decoder_for("cdr", schema)
                decoded = decoders[schema.id](message.data)
            else:
                assert channel.message_encoding == "json" and schema.encoding == "jsonschema"
                decoded = json.loads(message.data)
            out.setdefault(channel.topic, []).append((message.log_time, message.publish_time, decoded))
    return out


def test_run_writes_a_complete_log_with_every_signal(short_run):
    with open(short_run / "run.mcap", "rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics.message_count > 0
        topics = {channel.topic: channel for channel in summary.channels.values()}
        assert set(topics) == {TOPIC_RUN, TOPIC_EVENTS, "/log", TOPIC_SCENE}
        encodings = {topic: (channel.message_encoding, summary.schemas[channel.schema_id].encoding)
                     for topic, channel in topics.items()}
        assert encodings[TOPIC_RUN] == ("cdr", "ros2msg")
        for topic in (TOPIC_EVENTS, "/log", TOPIC_SCENE):
            assert encodings[topic] == ("json", "jsonschema")
            schema = summary.schemas[topics[topic].schema_id]
            assert json.loads(schema.data)["title"] == schema.name  # a JSON schema document, titled as registered
        assert summary.schemas[topics[TOPIC_SCENE].schema_id].name == "foxglove.SceneUpdate"
        assert summary.schemas[topics["/log"].schema_id].name == "foxglove.Log"
        counts = {ch.topic: summary.statistics.channel_message_counts[ch.id] for ch in summary.channels.values()}
        assert counts[TOPIC_RUN] == 500  # 5 s at 10 ms
        assert 90 <= counts[TOPIC_SCENE] <= 110  # 20 Hz
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
        attachments = {a.name: a for a in reader.iter_attachments()}

    decoded = _decoded(short_run / "run.mcap")
    # log_time is simulation time in ns (never the wall clock), and the message's own stamp
    times = []
    for log_time, publish_time, body in decoded[TOPIC_RUN]:
        assert log_time == round(body.time_s * 1e9) == publish_time
        assert body.timestamp.sec * 10**9 + body.timestamp.nanosec == log_time
        times.append(body.time_s)
    assert times[0] == 0.0 and times[-1] == pytest.approx(4.99) and np.all(np.diff(times) > 0)
    agent = body.agents.agent3
    for key in ("y_m", "y_ref_m", "theta_rad", "u_v", "u_commanded_v", "w_hat", "w_hat_norm", "w_max",
                "z", "x_r", "z_r", "x_measured", "friction_n", "cable_n"):
        assert hasattr(agent, key), key
    for key in ("e_m", "y_tilde_m", "time_s"):  # derived or shared: not in an agent's part (issue 24)
        assert not hasattr(agent, key), key
    assert hasattr(body, "adaptation_on") and hasattr(body.leader, "y0_m") and hasattr(body.plant, "qvel")
    assert not hasattr(body.plant, "qpos")  # the agents' y_m and theta_rad are the whole qpos here
    assert len(agent.w_hat) == 5 and len(agent.x_r) == 4 and agent.w_max == 2.0
    assert len(body.agents.agent2.w_hat) == 3  # the bare cart: 2 states, sigma = [1, x]
    assert math.isnan(decoded[TOPIC_RUN][0][2].agents.agent2.theta_rad)  # a bare cart has no angle

    run = metadata["mjbench.run"]
    assert run["mujoco_version"] == mujoco.__version__ and run["seed"] == "0" and "mjbench_version" in run
    assert run["schema_version"] == "3" and run["qpos_from_agents"] == "true" and run["nq"] == "5"
    assert {f["name"]: f["key"] for f in json.loads(run["law_fields"])}["W_hat_norm"] == "w_hat_norm"
    assert metadata["mjbench.end"]["state"] == "completed"
    assert attachments["plant.xml"].media_type == "application/xml"

    # the scenario in the log is the scenario that ran; the MJCF is its plant
    scenario = load_scenario_text(run["scenario_yaml"])
    assert scenario == load_scenario(Path(__file__).resolve().parents[1] / "scenarios/paper.yaml", ["duration=5", "analysis.window_start_s=1"])
    assert yaml.safe_load(run["scenario_yaml"]) == yaml.safe_load((short_run / "scenario.yaml").read_text())
    logged = mujoco.MjModel.from_xml_string(attachments["plant.xml"].data.decode())
    built = build_plant(plant_parts(scenario)).model
    assert (logged.nq, logged.nv, logged.na, logged.nu) == (built.nq, built.nv, built.na, built.nu)
    np.testing.assert_array_equal(logged.key_qpos, built.key_qpos)
    np.testing.assert_array_equal(logged.actuator_gear, built.actuator_gear)


def test_every_channel_decodes_with_readers_other_than_mjbench_and_agrees_with_replay(short_run):
    """Every message of every channel decodes with mcap_ros2's CDR decoder or json, the decoded
    values are the run's own in-memory record (timeseries.npz and metrics.json, written from the
    run, not from the log), the metrics recomputed from the decoded messages alone are
    metrics.json's, and mjbench's own reader (numpy over the fixed layout) gives the same."""
    decoded = _decoded(short_run / "run.mcap")
    assert {TOPIC_SCENE, "/log", TOPIC_EVENTS, TOPIC_RUN} <= set(decoded)
    stored = json.loads((short_run / "metrics.json").read_text())
    with np.load(short_run / "timeseries.npz") as archive:
        series = {name: archive[name] for name in archive.files}
    t = series["time_s"]
    assert t.size == 500 and t[0] == 0.0
    records = [m for _, _, m in decoded[TOPIC_RUN]]
    np.testing.assert_array_equal([m.time_s for m in records], t)
    np.testing.assert_array_equal([m.leader.y0_m for m in records], series["leader_output_m"])
    np.testing.assert_array_equal([m.leader.c_m for m in records], series["command_m"])
    np.testing.assert_array_equal([m.adaptation_on for m in records], series["adaptation_on"])
    window = (t >= stored["window_s"][0] - 1e-9) & (t <= stored["window_s"][1] + 1e-9)
    assert stored["window_s"] == [1.0, 5.0] and np.count_nonzero(window) == 400  # 1.00 .. 4.99 s at 10 ms
    y0 = np.array([m.leader.y0_m for m in records])
    for column, name in enumerate(NAMES):
        messages = [getattr(m.agents, name) for m in records]
        for key, array in (("y_m", "output_m"), ("y_ref_m", "reference_output_m"), ("theta_rad", "angle_rad"),
                           ("u_v", "voltage_v"), ("w_hat_norm", "weight_norm")):
            np.testing.assert_array_equal([getattr(m, key) for m in messages], series[array][:, column],
                                          err_msg=f"{name}.{key}")
        np.testing.assert_array_equal(np.array([m.w_hat for m in messages]), series[f"field:{name}/W_hat"])
        # the metrics, from the decoded messages alone (numpy, not mjbench.sim.metrics)
        y = np.array([m.y_m for m in messages])[window]
        y_ref = np.array([m.y_ref_m for m in messages])[window]
        u = np.array([m.u_v for m in messages])[window]
        theta = np.array([m.theta_rad for m in messages])[window]
        got = stored["agents"][name]
        assert got["rms_tracking_error_m"] == pytest.approx(np.sqrt(np.mean((y - y0[window]) ** 2)), rel=1e-12)
        assert got["rms_reference_error_m"] == pytest.approx(np.sqrt(np.mean((y - y_ref) ** 2)), rel=1e-12)
        assert got["max_abs_voltage_v"] == np.max(np.abs(u))
        assert got["max_weight_norm"] == max(m.w_hat_norm for m, inside in zip(messages, window) if inside)
        if name == "agent2":
            assert np.isnan(theta).all() and got["rms_pendulum_angle_rad"] is None
        else:
            assert got["rms_pendulum_angle_rad"] == pytest.approx(np.sqrt(np.mean(theta**2)), rel=1e-12)
    # the plant state: the voltages held are the agents' applied ones
    np.testing.assert_array_equal(np.array([m.plant.ctrl for m in records]), series["voltage_v"])
    # events: the run's own events (metrics.json), each once on /events and once as a foxglove.Log line
    events = [m for _, _, m in decoded[TOPIC_EVENTS]]
    assert [{k: e[k] for k in ("time_s", "kind", "agent", "detail")} for e in events[:-1]] == stored["events"]
    assert events[-1]["kind"] == "run_end" and events[-1]["time_s"] == 5.0
    for log_time, _, event in decoded[TOPIC_EVENTS]:
        assert event["timestamp"] == {"sec": int(event["time_s"]), "nsec": round(event["time_s"] % 1 * 1e9)}
        assert log_time == round(event["time_s"] * 1e9)
    assert [m["message"] for _, _, m in decoded["/log"]] == [f"{e['kind']}: {e['detail']}" for e in events]
    log = read_log(short_run / "run.mcap")
    for name in NAMES:
        messages = [getattr(m.agents, name) for m in records]
        signals = log.agent_signals[name]
        for key, ours in (("y_m", "y_m"), ("u_v", "u_v"), ("friction_n", "friction_n"), ("w_hat_norm", "W_hat_norm"),
                          ("z", "z"), ("theta_rad", "theta_rad"), ("cable_n", "cable_n")):
            np.testing.assert_array_equal([getattr(m, key) for m in messages], signals[ours], err_msg=f"{name}.{key}")
        np.testing.assert_array_equal(np.array([m.w_hat for m in messages]), signals["W_hat"])
        np.testing.assert_array_equal(np.array([m.x_measured for m in messages]), signals["x_measured"])
        # the derived signals the log no longer holds: the same float64 operations as the writer did before
        np.testing.assert_array_equal(signals["e_m"], signals["y_m"] - y0)
        np.testing.assert_array_equal(signals["y_tilde_m"], signals["y_m"] - signals["y_ref_m"])
    np.testing.assert_array_equal(np.array([m.plant.act for m in records]), log.states.act)
    np.testing.assert_array_equal(np.array([m.plant.qvel for m in records]), log.states.qvel)
    np.testing.assert_array_equal([m.leader.y0_m for m in records], log.series.leader_output_m)
    assert [m["kind"] for _, _, m in decoded[TOPIC_EVENTS]] == [e["kind"] for e in log.events]


def test_replay_rebuilds_metrics_and_series_from_the_log_alone(short_run, tmp_path):
    log = read_log(short_run / "run.mcap")
    assert log.finalized and not log.truncated and log.end["state"] == "completed"
    stored = json.loads((short_run / "metrics.json").read_text())
    rebuilt = log.metrics()
    assert rebuilt["agents"] == stored["agents"] and rebuilt["window_s"] == stored["window_s"]  # exact: JSON floats round-trip
    with np.load(short_run / "timeseries.npz") as series:
        for name in ("time_s", "output_m", "reference_output_m", "leader_output_m", "voltage_v", "weight_norm", "adaptation_on"):
            np.testing.assert_array_equal(getattr(log.series, name), series[name], err_msg=name)
        np.testing.assert_array_equal(log.series.angle_rad, series["angle_rad"])
    assert log.states.qpos.shape == (500, 5) and log.states.act.shape == (500, 3)
    np.testing.assert_array_equal(log.states.qpos[:, 0], log.series.output_m[:, 0])  # agent1's slide is qpos[0]

    out = tmp_path / "replayed"
    result = _cli("replay", str(short_run / "run.mcap"), "--out", str(out), cwd=short_run)
    assert result.returncode == 0, result.stderr
    assert "completed" in result.stdout and "agent3" in result.stdout
    assert json.loads((out / "metrics.json").read_text())["agents"] == stored["agents"]
    for name in ("tracking", "reference_agent1", "reference_agent2", "reference_agent3", "angles", "voltages", "weight_norms"):
        assert (out / "figures" / f"{name}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert mujoco.MjModel.from_xml_string((out / "plant.xml").read_text()).nq == 5


def test_replay_refuses_what_is_not_a_run_log(tmp_path, repo_root):
    bad = tmp_path / "not.mcap"
    bad.write_bytes(b"hello, I am not an MCAP file")
    result = _cli("replay", str(bad), cwd=repo_root)
    assert result.returncode == 2 and "not an MCAP file" in result.stderr and "Traceback" not in result.stderr
    result = _cli("replay", str(tmp_path / "missing.mcap"), cwd=repo_root)
    assert result.returncode == 2 and "no such log" in result.stderr


# --------------------------------------------------------------------------------------
# interruptions: real signals to a real process


def _count_messages(path: Path) -> tuple[int, float]:
    """(messages, last agent time) readable so far with a streaming reader (tolerates a cut tail)."""
    count, last = 0, -1.0
    try:
        with open(path, "rb") as stream:
            for record in StreamReader(stream).records:
                if type(record).__name__ == "Message":
                    count += 1
                    last = max(last, record.log_time / 1e9)
    except Exception:
        pass
    return count, last


def _start_run(out: Path, repo: str) -> subprocess.Popen:
    def default_sigint():  # a shell's background job inherits SIGINT ignored; Ctrl-C in a terminal is not
        signal.signal(signal.SIGINT, signal.SIG_DFL)

    return subprocess.Popen(
        [sys.executable, "-m", "mjbench.cli", "run", "scenarios/paper.yaml", "--out", str(out)],
        cwd=repo,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=default_sigint,
    )


def _wait_for_data(process: subprocess.Popen, log: Path, min_time_s: float, timeout_s: float = 60.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        assert process.poll() is None, process.communicate()
        if log.exists() and _count_messages(log)[1] >= min_time_s:
            return
        time.sleep(0.2)
    process.kill()
    raise AssertionError(f"no data up to t = {min_time_s} s in {log} after {timeout_s} s")


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_an_interrupted_run_leaves_a_finalized_log_and_says_where_it_stopped(tmp_path, repo_root, signum):
    out = tmp_path / "run"
    process = _start_run(out, repo_root)
    _wait_for_data(process, out / "run.mcap", 1.0)
    process.send_signal(signum)
    stdout, stderr = process.communicate(timeout=60)
    assert process.returncode == 130, stderr
    match = re.search(r"run stopped at t = ([0-9.]+) s", stderr)
    assert match, stderr
    stopped_at = float(match.group(1))
    assert "Traceback" not in stderr and str(out / "run.mcap") in stderr
    with open(out / "run.mcap", "rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()  # the summary and footer were written
        assert summary is not None and summary.statistics.message_count > 0
        last = max(m.log_time for _, _, m in reader.iter_messages(topics=[TOPIC_RUN])) / 1e9
        end = {m.name: m.metadata for m in reader.iter_metadata()}["mjbench.end"]
    assert stopped_at - 0.011 <= last <= stopped_at  # everything up to the moment it stopped
    assert end["state"] == "interrupted" and float(end["time_s"]) == pytest.approx(stopped_at, abs=1e-3)
    log = read_log(out / "run.mcap")
    assert log.finalized and log.series.time_s[-1] == pytest.approx(last)
    assert log.events[-1]["kind"] == "run_end" and "interrupted" in log.events[-1]["detail"]


def test_a_killed_run_leaves_every_flushed_chunk_readable(tmp_path, repo_root):
    out = tmp_path / "run"
    log_path = out / "run.mcap"
    process = _start_run(out, repo_root)
    _wait_for_data(process, log_path, 2.0)  # at least two 1 s chunks on disk
    process.send_signal(signal.SIGKILL)
    process.communicate(timeout=30)
    assert process.returncode == -signal.SIGKILL
    with open(log_path, "rb") as stream:  # no footer: the seeking reader finds no summary
        try:
            summary = make_reader(stream).get_summary()
        except Exception:
            summary = None
        assert summary is None
    count, last = _count_messages(log_path)  # the streaming reader gets every complete chunk
    assert count > 200 and last >= 2.0  # one /run message per 10 ms record, a /scene per 50 ms
    log = read_log(log_path)
    assert not log.finalized and log.end is None and "not finalized" in log.ended()
    assert log.series.time_s[0] == 0.0 and log.last_time_s >= 1.99
    assert np.all(np.diff(log.series.time_s) > 0) and log.series.output_m.shape[1] == 3
    metrics = read_log(log_path).metrics()  # and the run's numbers up to there
    assert set(metrics["agents"]) == set(NAMES)
    assert log.metadata["scenario_name"] == "paper" and "<mujoco" in log.mjcf


# an interrupted compare keeps no log of an arm that did not finish: tests/test_signals.py (the pool's signal rule)


def test_scene_and_log_messages_carry_every_key_foxglove_requires(short_run):
    """The required keys of foxglove.SceneUpdate / SceneEntity and foxglove.Log, as listed in
    the JSON schemas of foxglove-sdk (schemas/jsonschema/SceneUpdate.json, Log.json)."""
    entity_keys = {"timestamp", "frame_id", "id", "lifetime", "frame_locked", "metadata", "arrows", "cubes", "spheres",
                   "cylinders", "lines", "triangles", "texts", "models"}
    with open(short_run / "run.mcap", "rb") as stream:
        reader = make_reader(stream)
        scenes = [json.loads(m.data) for _, _, m in reader.iter_messages(topics=[TOPIC_SCENE])]
    assert scenes and all({"deletions", "entities"} <= set(s) for s in scenes)
    for scene in scenes[:5]:
        for entity in scene["entities"]:
            assert entity_keys <= set(entity), entity_keys - set(entity)
            assert set(entity["timestamp"]) == {"sec", "nsec"} and 0 <= entity["timestamp"]["nsec"] <= 999_999_999
            for cube in entity["cubes"]:
                assert {"pose", "size", "color"} <= set(cube) and set(cube["color"]) == {"r", "g", "b", "a"}
                assert set(cube["pose"]["orientation"]) == {"x", "y", "z", "w"}
    with open(short_run / "run.mcap", "rb") as stream:
        logs = [json.loads(m.data) for _, _, m in make_reader(stream).iter_messages(topics=["/log"])]
    assert logs and all({"timestamp", "level", "message", "name", "file", "line"} <= set(entry) for entry in logs)
    assert all(entry["level"] in (1, 2, 3, 4, 5) for entry in logs)  # foxglove.LogLevel: DEBUG .. FATAL


def test_names_that_would_share_a_message_field_are_refused():
    """Agents and law fields become ROS 2 field names (lower case): two that map to one are refused."""
    from types import SimpleNamespace

    from mjbench.io.mcap_log import agent_keys, law_field_keys

    assert agent_keys(["agent1", "Cart-2"]) == {"agent1": "agent1", "Cart-2": "cart_2"}
    with pytest.raises(ValueError, match="agents 'Cart' and 'cart' would both be logged as 'cart'"):
        agent_keys(["Cart", "cart"])
    with pytest.raises(ValueError, match="the law's field 'w' would be logged as 'w', which 'W' already is"):
        law_field_keys([SimpleNamespace(name="W"), SimpleNamespace(name="w")])
    with pytest.raises(ValueError, match="the law's field 'e_m' would be logged as 'e_m', which 'e_m' already is"):
        law_field_keys([SimpleNamespace(name="e_m")])  # replay computes e_m: a law may not log one
