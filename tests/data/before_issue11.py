"""How tests/data/before_issue11.json was made: the outputs of mjbench before the binary run log.

Run from a checkout of commit 4101fff (the last commit with the JSON log), with that checkout
importable (``PYTHONPATH=.``)::

    git worktree add /tmp/old 4101fff && cd /tmp/old
    PYTHONPATH=. python /path/to/tests/data/before_issue11.py /path/to/tests/data/before_issue11.json

For three short runs it keeps the metrics, the log's events, the figure names and a SHA-256
of every logged signal as replay reads it (tests/test_run_log.py compares a run made now).
"""

import hashlib
import json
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
    "consensus": ["scenarios/paper.yaml", "--set", "duration=20", "--set", "controller.law=consensus"],
}


def digests(log) -> dict:
    out = {}
    for agent, signals in log.agent_signals.items():
        for key, values in signals.items():
            out[f"{agent}/{key}"] = hashlib.sha256(np.ascontiguousarray(values, dtype=float).tobytes()).hexdigest()
    for key in ("qpos", "qvel", "act", "ctrl", "time_s"):
        out[f"state/{key}"] = hashlib.sha256(np.ascontiguousarray(getattr(log.states, key)).tobytes()).hexdigest()
    return out


def scene_digest(path) -> str:
    """SHA-256 of every /scene message's bytes, in order (JSON then and now)."""
    from mcap.reader import make_reader

    digest = hashlib.sha256()
    with open(path, "rb") as stream:
        for _, _, message in make_reader(stream).iter_messages(topics=["/scene"]):
            digest.update(message.data)
    return digest.hexdigest()


def main(target: str) -> None:
    out = {"made_by": "mjbench at commit 4101fff (JSON log, per-record Python sink), tests/data/before_issue11.py",
           "mujoco_version": mujoco.__version__, "runs": {}}
    with tempfile.TemporaryDirectory() as tmp:
        for name, args in RUNS.items():
            folder = Path(tmp) / name
            subprocess.run([sys.executable, "-m", "mjbench.cli", "run", *args, "--out", str(folder)], check=True,
                           capture_output=True)
            log = read_log(folder / "run.mcap")
            out["runs"][name] = {"args": args, "metrics": json.loads((folder / "metrics.json").read_text()),
                                 "events": log.events, "figures": sorted(p.name for p in (folder / "figures").glob("*.png")),
                                 "digests": digests(log), "scene": scene_digest(folder / "run.mcap"),
                                 "log_bytes": (folder / "run.mcap").stat().st_size}
    Path(target).write_text(json.dumps(out, indent=1, default=str))


if __name__ == "__main__":
    main(sys.argv[1])
