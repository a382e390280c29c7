"""Broken input: every file in tests/data/bad_scenarios gets one clear line, exit code 2, no
traceback and no output written; a fuzz test feeds random documents to the loader."""

import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from mjbench.cli import main
from mjbench.errors import MjbenchInputError
from mjbench.platform.builder import build_plant
from mjbench.scenario import load_scenario_text
from mjbench.scenario.yaml_io import parse_yaml
from mjbench.scenario.parts import plant_parts

REPO = Path(__file__).resolve().parents[1]
BAD = sorted((REPO / "tests" / "data" / "bad_scenarios").glob("*.yaml"))


def _expected(path: Path) -> str:
    first = path.read_text().splitlines()[0]
    assert first.startswith("# expect: "), f"{path.name} must start with '# expect: <message fragment>'"
    return first[len("# expect: ") :]


@pytest.mark.parametrize("path", BAD, ids=[p.stem for p in BAD])
@pytest.mark.parametrize("command", ["run", "model", "design"])
def test_broken_scenario_is_refused_in_one_line(path, command, tmp_path, capsys):
    out = tmp_path / "out"
    args = [command, str(path)] + (["--out", str(out / "plant.xml" if command == "model" else out)] if command != "design" else [])
    code = main(args)
    captured = capsys.readouterr()
    assert code == 2, captured
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert _expected(path) in lines[0], lines[0]
    assert str(path) in lines[0], "the message must name the file"
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_no_traceback_from_a_real_process(tmp_path):
    path = REPO / "tests" / "data" / "bad_scenarios" / "python_object.yaml"
    result = subprocess.run(
        [sys.executable, "-m", "mjbench.cli", "run", str(path), "--out", str(tmp_path / "x")],
        capture_output=True, text=True,
    )
    assert result.returncode == 2 and "Traceback" not in result.stderr and not (tmp_path / "x").exists()
    assert "pwned" not in result.stdout


def test_missing_scenario_file(tmp_path, capsys):
    assert main(["run", str(tmp_path / "nope.yaml"), "--out", str(tmp_path / "o")]) == 2
    assert "scenario file not found" in capsys.readouterr().err


KEYS = ["name", "duration", "seed", "physics", "control", "platform", "uncertainty", "sensors", "graph",
        "leader", "controller", "adaptation", "analysis", "faults", "safety", "carts", "timestep_s", "mass_kg",
        "friction", "coulomb_n", "kind", "agent", "preset", "edges", "x"]
scalars = st.one_of(
    st.none(), st.booleans(), st.integers(-10**6, 10**6), st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=8), st.sampled_from(["long", "none", "chain", "ring", "off", "on", "agent1", "sensor_bias"]),
)
documents = st.recursive(
    scalars,
    lambda children: st.one_of(st.lists(children, max_size=4), st.dictionaries(st.sampled_from(KEYS), children, max_size=5)),
    max_leaves=20,
)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.dictionaries(st.sampled_from(KEYS), documents, max_size=6))
def test_fuzz_loader_accepts_or_refuses_cleanly(document):
    import yaml

    text = yaml.safe_dump(document)
    try:
        scenario = load_scenario_text(text, source="fuzz.yaml")
    except MjbenchInputError as error:
        assert str(error).startswith("fuzz.yaml: ")
        return
    build_plant(plant_parts(scenario))  # whatever the loader accepts must build


@settings(max_examples=200, deadline=None)
@given(st.text(max_size=60))
def test_fuzz_arbitrary_text(text):
    """Any text is a scenario (an empty document or a mapping the schema takes) or one line
    naming the source, of the kind the YAML parser's own verdict on the text calls for."""
    import yaml

    try:
        document = yaml.safe_load(text)
    except yaml.YAMLError:
        document = yaml.YAMLError  # malformed: the loader must say so
    try:
        scenario = load_scenario_text(text, source="t.yaml")
    except MjbenchInputError as error:
        message = str(error)
        assert message.startswith("t.yaml: ") and "\n" not in message, message
        if document is yaml.YAMLError:
            assert message.startswith("t.yaml: malformed YAML"), message
        elif document is not None and not isinstance(document, dict):
            prefix = "t.yaml: a scenario must be a mapping of keys (name, duration, platform, ...), got a "
            # the scalar's type may differ (PyYAML reads YAML 1.1, the loader 1.2's booleans and floats)
            assert message.startswith(prefix) and message[len(prefix):] in (
                "str", "int", "float", "bool", "list", "date", "datetime", "bytes", "set"), message
        return
    assert document is None or isinstance(document, dict), (text, document)
    assert scenario.duration > 0 and scenario.name


def test_yaml_never_constructs_objects(tmp_path, capsys):
    import yaml

    marker = tmp_path / "constructed"
    text = f"duration: !!python/object/apply:os.system ['touch {marker}']\n"
    tag = "tag:yaml.org,2002:python/object/apply:os.system"
    with pytest.raises(yaml.constructor.ConstructorError, match=f"^could not determine a constructor for the tag '{tag}'"):
        parse_yaml(text)
    with pytest.raises(MjbenchInputError) as refused:
        load_scenario_text(text, source="t.yaml")
    assert str(refused.value) == f"t.yaml: malformed YAML at line 1, column 11: could not determine a constructor for the tag '{tag}'"
    path = tmp_path / "object.yaml"
    path.write_text(text)
    assert main(["design", str(path)]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err == f"mjbench design: error: {path}: malformed YAML at line 1, column 11: could not determine a constructor for the tag '{tag}'\n"
    assert not marker.exists()  # os.system never ran


def test_a_scalar_pyyaml_cannot_convert_is_refused_in_one_line(tmp_path, capsys):
    path = tmp_path / "float.yaml"
    path.write_text("duration: ._\n")
    assert main(["design", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"mjbench design: error: {path}: ") and err.count("\n") == 1
