"""The Foxglove layout of a run log (mjbench.io.foxglove_layout, ``mjbench layout``).

No Foxglove app runs here, so what is checked is what would make a layout show nothing:
every plotted series names a topic of the log and a field its messages really have (decoded
with mcap_ros2, independently of the layout's own schema reading), every panel of the tree has
settings and every setting a place in the tree, the 3-D and log panels watch the log's
/scene and /log, and the layout shipped in docs/foxglove/ is the one the command writes.
"""

import json
from pathlib import Path

import pytest

from mjbench.cli import main
from mjbench.io.foxglove_layout import log_fields, run_layout

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    root = tmp_path_factory.mktemp("layout")
    assert main(["run", "paper", "--set", "duration=11", "--out", str(root / "thesis")]) == 0
    assert main(["run", "paper", "--set", "duration=11", "--set", "controller.law=consensus", "--out", str(root / "consensus")]) == 0
    return root


def _leaves(tree) -> list[str]:
    if isinstance(tree, str):
        return [tree]
    assert set(tree) == {"first", "second", "direction", "splitPercentage"}, tree
    assert tree["direction"] in ("row", "column") and 0 < tree["splitPercentage"] < 100
    return _leaves(tree["first"]) + _leaves(tree["second"])


def _first_messages(log: Path) -> dict:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    first = {}
    with open(log, "rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        cdr = [c.topic for c in reader.get_summary().channels.values() if c.message_encoding == "cdr"]
        for _, channel, _, message in reader.iter_decoded_messages(topics=cdr):
            first.setdefault(channel.topic, message)
            if len(first) == len(cdr):
                break
    return first


def test_every_plotted_series_is_a_field_the_log_has(logs):
    log = logs / "thesis" / "run.mcap"
    layout = run_layout(log_fields(log))
    decoded = _first_messages(log)
    plots = {panel: cfg for panel, cfg in layout["configById"].items() if panel.startswith("Plot!")}
    assert {"Plot!agent1", "Plot!agent2", "Plot!agent3", "Plot!weights", "Plot!voltages", "Plot!angles"} <= set(plots)
    for panel, cfg in plots.items():
        assert cfg["paths"], panel
        for series in cfg["paths"]:
            topic, *fields = series["value"].split(".")  # Foxglove's message path: /topic.field.field
            assert topic in decoded, (panel, series["value"])
            value = decoded[topic]
            for field in fields:
                assert hasattr(value, field), (panel, series["value"])
                value = getattr(value, field)
            assert isinstance(value, (float, bool)), (panel, series["value"])
            assert series["timestampMethod"] == "receiveTime" and series["enabled"]
    assert [s["value"] for s in plots["Plot!agent3"]["paths"]] == [
        "/run.agents.agent3.y_m", "/run.agents.agent3.y_ref_m", "/run.leader.y0_m"]
    assert {s["value"] for s in plots["Plot!weights"]["paths"]} >= {f"/run.agents.agent{i}.w_hat_norm" for i in (1, 2, 3)}


def test_the_tree_and_the_panels_agree(logs):
    layout = run_layout(log_fields(logs / "thesis" / "run.mcap"))
    leaves = _leaves(layout["layout"])
    assert sorted(leaves) == sorted(layout["configById"]) and len(set(leaves)) == len(leaves)
    assert layout["configById"]["3D!scene"]["topics"] == {"/scene": {"visible": True}}
    assert layout["configById"]["RosOut!events"]["topicToRender"] == "/log"
    assert all(panel.split("!")[0] in {"Plot", "3D", "RosOut", "RawMessages"} for panel in leaves)


def test_a_law_without_weights_gets_no_weights_plot(logs):
    fields = log_fields(logs / "consensus" / "run.mcap")
    assert "agents.agent1.y_m" in fields["/run"] and "agents.agent1.w_hat_norm" not in fields["/run"]
    assert "Plot!weights" not in run_layout(fields)["configById"]


def test_the_shipped_paper_layout_is_what_the_command_writes(logs, tmp_path, capsys):
    out = tmp_path / "layout.json"
    assert main(["layout", str(logs / "thesis"), "--out", str(out)]) == 0
    assert "Import from file" in capsys.readouterr().out
    assert json.loads(out.read_text()) == json.loads((REPO / "docs" / "foxglove" / "paper_layout.json").read_text())


@pytest.mark.parametrize("make, message", [
    (lambda d: d, "no run.mcap in this folder"),
    (lambda d: d / "missing.mcap", "no such file or folder"),
    (lambda d: (d / "text.mcap").write_text("not mcap") and d / "text.mcap", "cannot read it as an MCAP log"),
])
def test_bad_input_is_one_line_and_exit_2(make, message, tmp_path, capsys):
    source = make(tmp_path)
    assert main(["layout", str(source), "--out", str(tmp_path / "out.json")]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and message in err
    assert not (tmp_path / "out.json").exists()
