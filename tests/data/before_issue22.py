"""How tests/data/before_issue22.json was made: the outputs of mjbench before the one stepping core.

Run from a checkout of commit 76e2118 (the last commit with three stepping loops: the runner,
the Monte Carlo batch and the PettingZoo environment), with that checkout importable::

    git worktree add /tmp/old 76e2118 && cd /tmp/old
    PYTHONPATH=. python /path/to/tests/data/before_issue22.py /path/to/tests/data/before_issue22.json

For short runs through each loop it keeps the metrics object (events and end included) and a
SHA-256 of every recorded signal; tests/test_stepping_core.py makes the same runs now and
compares.
"""

import hashlib
import json
import sys

import mujoco
import numpy as np

from mjbench.scenario import load_scenario

SIGNALS = ("time_s", "output_m", "reference_output_m", "leader_output_m", "angle_rad", "voltage_v", "weight_norm")

# name: (scenario, overrides); each runs with the reference and the compiled implementation
RUNS = {
    "paper": ("paper", ["duration=30"]),
    "combined": ("adverse/combined", ["duration=70"]),
    "sensor_stuck": ("adverse/sensor_stuck", ["duration=90"]),
    "sensor_stuck_stop": ("adverse/sensor_stuck", ["duration=90", "safety.on_failure=stop"]),
    "consensus_faults": ("adverse/link_delay", ["duration=50", "controller.law=consensus"]),
    "switch": ("paper", ["duration=20", "adaptation.switch_time_s=5.0", "leader.command.start_s=1.0"]),
}
# the runs also made with the reference (Python) controller; the others only with the compiled one
# (the two are compared bit for bit by tests/test_fast_*.py; these two cover the reference path)
REFERENCE = ("switch", "consensus_faults")
BATCH = ("adverse/sensor_stuck", ["duration=90"], (0, 1, 2))
ENV = ("paper", ["duration=3", "leader.command.start_s=0.0", "adaptation.switch_time_s=1.0",
                 "analysis.window_start_s=0.0"])


def digests(series) -> dict:
    out = {}
    for key in SIGNALS:
        values = getattr(series, key)
        out[key] = hashlib.sha256(np.ascontiguousarray(values, dtype=float).tobytes()).hexdigest()
    return out


def clean(metrics: dict) -> dict:
    return json.loads(json.dumps(metrics, default=float))


def main(target: str) -> None:
    from mjbench.batch.montecarlo import MonteCarlo
    from mjbench.batch.variations import with_overrides
    from mjbench.envs.parallel import parallel_env
    from mjbench.envs.policy import LawPolicy, run_episode
    from mjbench.runner import run_scenario

    out = {"made_by": "mjbench at commit 76e2118 (three stepping loops), tests/data/before_issue22.py",
           "mujoco_version": mujoco.__version__, "runs": {}, "batch": [], "env": {}}
    for name, (scenario, overrides) in RUNS.items():
        for implementation in ("reference", "fast") if name in REFERENCE else ("fast",):
            s = load_scenario(scenario, overrides + [f"controller.implementation={implementation}"])
            result = run_scenario(s, progress=False)
            out["runs"][f"{name}/{implementation}"] = {"metrics": clean(result.metrics), "signals": digests(result.series),
                                                       "steps": result.steps}
    scenario, overrides, seeds = BATCH
    base = load_scenario(scenario, overrides)
    runs = MonteCarlo([with_overrides(base, {"seed": seed}) for seed in seeds], nthread=1).run_monitored()
    for run in runs:
        out["batch"].append({"metrics": clean(run.metrics), "signals": digests(run.series), "steps": run.steps})
    for label, (scenario, overrides) in (("paper", ENV),):
        env = parallel_env(load_scenario(scenario, overrides), message="action")
        result = run_episode(env, LawPolicy(env, "thesis"))
        out["env"][label] = {"metrics": clean(result["metrics"]), "signals": digests(env.series()),
                             "returns": result["returns"]}
    with open(target, "w") as stream:
        json.dump(out, stream, indent=1, sort_keys=True)
        stream.write("\n")


if __name__ == "__main__":
    main(sys.argv[1])
