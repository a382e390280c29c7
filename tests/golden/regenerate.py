"""Regenerate tests/golden/paper_rms.json (the regression values of the paper scenario).

    python tests/golden/regenerate.py            # the 150 s horizon used by the default tests (~30 s)
    python tests/golden/regenerate.py --full     # also the full 500 s experiment (~3 min)

Review the diff before committing: a change in these numbers is a change in behaviour.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import mujoco

from mjbench.scenario import load_scenario
from mjbench.sim.runner import comparison_arms, run_many

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
GOLDEN = HERE / "paper_rms.json"
HORIZONS = {"short": ["duration=150"], "full": []}
KEYS = ("rms_tracking_error_m", "rms_reference_error_m", "rms_pendulum_angle_rad")
RELATIVE_TOLERANCE = 0.05


def horizon_scenarios(horizon: str):
    scenario = load_scenario(REPO / "scenarios" / "paper.yaml", HORIZONS[horizon])
    return {f"{horizon}/{arm}": s for arm, s in comparison_arms(scenario).items()}


def golden_entry(metrics: dict) -> dict:
    return {agent: {k: values[k] for k in KEYS} for agent, values in metrics["agents"].items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--full", action="store_true", help="also regenerate the 500 s values")
    args = parser.parse_args()
    existing = json.loads(GOLDEN.read_text()) if GOLDEN.exists() else {}
    horizons = ["short", "full"] if args.full else ["short"]
    scenarios = {}
    for horizon in horizons:
        scenarios.update(horizon_scenarios(horizon))
    results = run_many(scenarios, jobs=2)
    values = existing.get("values", {})
    for key, result in results.items():
        horizon, arm = key.split("/")
        values.setdefault(horizon, {})[arm] = golden_entry(result.metrics)
    document = {
        "about": "RMS metrics of scenarios/paper.yaml, both arms; regenerate with python tests/golden/regenerate.py [--full]",
        "mujoco_version": mujoco.__version__,
        "relative_tolerance": RELATIVE_TOLERANCE,
    "tolerance_note": "a 1e-12 rad change of one initial angle moves these RMS values by ~2 % (stick-slip + quantization are chaotic); 5 % allows for floating-point differences between machines",
        "overrides": HORIZONS,
        "values": values,
    }
    GOLDEN.write_text(json.dumps(document, indent=2) + "\n")
    print(f"wrote {GOLDEN}")


if __name__ == "__main__":
    main()
