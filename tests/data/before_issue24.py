"""How tests/data/before_issue24.json was made: the outputs of mjbench before issue 24 (the log
of schema version 2: /agents/NAME, /leader, /plant/state channels; the 3-D scene unrounded).

Run from a checkout of commit b2eb700 (the last commit before issue 24), with that checkout
importable (``PYTHONPATH=.``)::

    git worktree add /tmp/old b2eb700 && cd /tmp/old
    PYTHONPATH=. python /path/to/tests/data/before_issue24.py /path/to/tests/data/before_issue24.json

For short runs of ``mjbench run`` (and one ``mjbench compare``) it keeps metrics.json, the log's events in file order, a
SHA-256 of every signal as ``mjbench replay`` reads it (agents' signals, plant states, leader),
of every array of timeseries.npz, of every figure's pixels (decoded, so a PNG written with
other compression settings compares equal), of the 3-D scene's poses rounded to 5 decimals (the
scene of schema version 3 is rounded so), and the log's size. tests/test_log_content.py makes
the same runs now and compares.
"""

import hashlib
import json
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import mujoco
import numpy as np

from mjbench.io.replay import read_log

RUNS = {
    "paper": ["scenarios/paper.yaml", "--set", "duration=30"],
    "combined": ["scenarios/adverse/combined.yaml", "--set", "duration=70"],
    "safety_filter": ["scenarios/adverse/safety_filter.yaml", "--set", "duration=60"],
    "consensus": ["scenarios/paper.yaml", "--set", "duration=20", "--set", "controller.law=consensus"],
    "reference": ["scenarios/paper.yaml", "--set", "duration=12", "--set", "controller.implementation=reference",
                  "--set", "adaptation.switch_time_s=2.0"],
}


COMPARE = {"paper_compare": ["scenarios/paper.yaml", "--set", "duration=30"]}


def _sha(array) -> str:
    array = np.ascontiguousarray(array)
    if array.dtype == bool:
        array = array.astype(np.uint8)
    return hashlib.sha256(array.tobytes()).hexdigest()


def digests(log) -> dict:
    out = {}
    for agent, signals in log.agent_signals.items():
        for key, values in signals.items():
            out[f"{agent}/{key}"] = _sha(np.asarray(values, dtype=float))
    for key in ("qpos", "qvel", "act", "ctrl", "time_s"):
        out[f"state/{key}"] = _sha(np.asarray(getattr(log.states, key), dtype=float))
    for key, values in log.leader.items():
        out[f"leader/{key}"] = _sha(np.asarray(values, dtype=float))
    return out


def series_digests(path: Path) -> dict:
    with np.load(path) as archive:
        return {name: _sha(archive[name]) for name in sorted(archive.files)}


def figure_digests(folder: Path) -> dict:
    from PIL import Image

    out = {}
    for png in sorted(folder.glob("*.png")):
        with Image.open(png) as image:
            out[png.name] = hashlib.sha256(np.asarray(image.convert("RGBA")).tobytes()).hexdigest()
    return out


def _poses(value, out: list) -> None:
    if isinstance(value, dict):
        if "pose" in value:
            pose = value["pose"]
            out += [pose["position"][k] for k in "xyz"] + [pose["orientation"][k] for k in "xyzw"]
        for key, item in value.items():
            if key != "pose":
                _poses(item, out)
    elif isinstance(value, list):
        for item in value:
            _poses(item, out)


def scene_digest(path: Path) -> str:
    """SHA-256 of the poses of every /scene message (positions, orientations), rounded to 5
    decimals as numpy rounds, -0.0 counted as 0.0 (a viewer draws them alike), in order."""
    from mcap.reader import make_reader

    numbers: list = []
    with open(path, "rb") as stream:
        for _, _, message in make_reader(stream).iter_messages(topics=["/scene"]):
            _poses(json.loads(message.data), numbers)
    return _sha(np.round(np.array(numbers, dtype=float), 5) + 0.0)


def main(target: str) -> None:
    out = {"made_by": "mjbench at commit b2eb700 (log schema version 2), tests/data/before_issue24.py",
           "mujoco_version": mujoco.__version__, "runs": {}}
    with tempfile.TemporaryDirectory() as tmp:
        for name, args in RUNS.items():
            folder = Path(tmp) / name
            subprocess.run([sys.executable, "-m", "mjbench.cli", "run", *args, "--out", str(folder)], check=True,
                           capture_output=True)
            log = read_log(folder / "run.mcap")
            out["runs"][name] = {"args": args, "metrics": json.loads((folder / "metrics.json").read_text()),
                                 "events": log.events, "digests": digests(log),
                                 "series": series_digests(folder / "timeseries.npz"),
                                 "figures": figure_digests(folder / "figures"),
                                 "scene": scene_digest(folder / "run.mcap"),
                                 "log_bytes": (folder / "run.mcap").stat().st_size}
        out["compare"] = {}
        for name, args in COMPARE.items():
            folder = Path(tmp) / name
            subprocess.run([sys.executable, "-m", "mjbench.cli", "compare", *args, "--out", str(folder), "--no-report"],
                           check=True, capture_output=True)
            out["compare"][name] = compare_outputs(folder)
            out["compare"][name]["args"] = args
    Path(target).write_text(json.dumps(out, indent=1, default=str) + "\n")


def compare_outputs(folder: Path) -> dict:
    """What ``mjbench compare`` wrote: comparison.json, the side-by-side figures' pixels, and per
    arm its metrics.json, figures, time series and logged signals."""
    arms = {}
    for arm in ("adaptive_off", "adaptive_on"):
        log = read_log(folder / arm / "run.mcap")
        arms[arm] = {"metrics": json.loads((folder / arm / "metrics.json").read_text()),
                     "figures": figure_digests(folder / arm / "figures"),
                     "series": series_digests(folder / arm / "timeseries.npz"), "digests": digests(log),
                     "events": log.events}
    return {"comparison": json.loads((folder / "comparison.json").read_text()),
            "figures": figure_digests(folder / "figures"), "arms": arms}


if __name__ == "__main__":
    main(sys.argv[1])
