"""The outputs of ``mjbench run`` are what they were before issue 24 (tests/data/before_issue24.json,
made at commit b2eb700 by tests/data/before_issue24.py: log schema version 2, the Python
stepping loop, the old figures): metrics.json, the events in the log's order, every signal as
``mjbench replay`` reads it (the agents' e_m and y~ now computed on reading, the plant's qpos
from the agents' y_m and theta_rad), timeseries.npz, every figure's pixels, and the 3-D
scene's poses to the 5 decimals it now keeps; and the log is smaller."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import pytest

from mjbench.io.replay import read_log

REPO = Path(__file__).resolve().parents[1]
DATA = REPO / "tests" / "data"
BEFORE = json.loads((DATA / "before_issue24.json").read_text())


def _maker():
    spec = importlib.util.spec_from_file_location("before_issue24", DATA / "before_issue24.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("name", sorted(BEFORE["runs"]))
def test_a_run_gives_what_it_gave_before_issue_24(name, tmp_path):
    import mujoco

    if mujoco.__version__ != BEFORE["mujoco_version"]:
        pytest.skip(f"made with MuJoCo {BEFORE['mujoco_version']}, this is {mujoco.__version__}")
    made = _maker()
    run = BEFORE["runs"][name]
    out = tmp_path / name
    done = subprocess.run([sys.executable, "-m", "mjbench.cli", "run", *run["args"], "--out", str(out)], cwd=REPO,
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert json.loads((out / "metrics.json").read_text()) == run["metrics"]
    log = read_log(out / "run.mcap")
    assert log.events == run["events"]
    digests = made.digests(log)
    assert set(digests) == set(run["digests"])
    assert {k: v for k, v in digests.items() if run["digests"][k] != v} == {}
    assert made.series_digests(out / "timeseries.npz") == run["series"]
    assert made.figure_digests(out / "figures") == run["figures"]
    assert made.scene_digest(out / "run.mcap") == run["scene"]
    size = (out / "run.mcap").stat().st_size
    assert size < 0.8 * run["log_bytes"], (size, run["log_bytes"])


@pytest.mark.parametrize("name", sorted(BEFORE["compare"]))
def test_a_comparison_gives_what_it_gave_before_issue_24(name, tmp_path):
    """``mjbench compare``: the arms' folders now written by their workers and every figure drawn
    after the arms in two processes; the same files as before."""
    import mujoco

    if mujoco.__version__ != BEFORE["mujoco_version"]:
        pytest.skip(f"made with MuJoCo {BEFORE['mujoco_version']}, this is {mujoco.__version__}")
    run = BEFORE["compare"][name]
    out = tmp_path / name
    done = subprocess.run([sys.executable, "-m", "mjbench.cli", "compare", *run["args"], "--out", str(out), "--no-report"],
                          cwd=REPO, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert _maker().compare_outputs(out) == {key: value for key, value in run.items() if key != "args"}
