"""Regenerate tests/golden/paper_rms.json (the regression values of the paper scenario).

    python tests/golden/regenerate.py                 # the 150 s horizon used by the default tests (~10 s)
    python tests/golden/regenerate.py --full          # also the full 500 s experiment
    python tests/golden/regenerate.py --spread 8      # also re-measure the chaotic spread (below)

Review the diff before committing: a change in these numbers is a change in behaviour.

How the values are compared (tests/test_paper_claims.py):

* on the MuJoCo version that made them (``mujoco_version``) they are exact up to
  ``same_version_relative_tolerance`` (1e-9): the run is deterministic, bit for bit, on one
  version (the compiled controller is built with ``-ffp-contract=off``);
* on any other MuJoCo version, to ``cross_version_relative_tolerance``. Stick-slip friction and
  encoder quantization make these RMS values chaotic: a change of one pendulum's start angle by
  1e-12 rad (``--spread``) moves them by up to ``spread.max_relative_change``, and another MuJoCo
  build changes the floating-point round-off by at least as much. The tolerance is twice the
  larger of the measured spread and the largest change measured between two MuJoCo versions
  (``measured_across_versions``), never an assertion that fails because a newer MuJoCo exists.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import mujoco

from mjbench.scenario import load_scenario
from mjbench.runner import comparison_arms, run_many

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
GOLDEN = HERE / "paper_rms.json"
HORIZONS = {"short": ["duration=150"], "full": []}
KEYS = ("rms_tracking_error_m", "rms_reference_error_m", "rms_pendulum_angle_rad")
SAME_VERSION_RELATIVE_TOLERANCE = 1e-9
SPREAD_ANGLE_RAD = 1e-12


def horizon_scenarios(horizon: str, overrides=()):
    scenario = load_scenario(REPO / "scenarios" / "paper.yaml", HORIZONS[horizon] + list(overrides))
    return {f"{horizon}/{arm}": s for arm, s in comparison_arms(scenario).items()}


def golden_entry(metrics: dict) -> dict:
    return {agent: {k: values[k] for k in KEYS} for agent, values in metrics["agents"].items()}


def largest_relative_change(a: dict, b: dict) -> float:
    """max |b/a - 1| over every (arm, agent, key) of two ``values[horizon]`` mappings."""
    worst = 0.0
    for arm, agents in a.items():
        for agent, values in agents.items():
            for key, value in values.items():
                if value is not None:
                    worst = max(worst, abs(b[arm][agent][key] / value - 1.0))
    return worst


def measure_spread(count: int) -> dict:
    """The largest relative change of the 150 s values when agent 3's pendulum starts k * 1e-12 rad off, k = 1..count."""
    scenarios = {}
    for k in range(1, count + 1):
        for key, s in horizon_scenarios("short", [f"platform.carts.agent3.initial_angle_rad={k * SPREAD_ANGLE_RAD!r}"]).items():
            scenarios[f"{k}/{key}"] = s
    scenarios.update(horizon_scenarios("short"))
    results = run_many(scenarios, jobs=2)
    base = {key.split("/")[1]: golden_entry(r.metrics) for key, r in results.items() if key.startswith("short/")}
    changes = []
    for k in range(1, count + 1):
        moved = {key.split("/")[2]: golden_entry(r.metrics) for key, r in results.items() if key.startswith(f"{k}/")}
        changes.append(largest_relative_change(base, moved))
    return {"perturbation": f"agent3 initial_angle_rad = k * {SPREAD_ANGLE_RAD:g}, k = 1..{count}", "horizon": "short",
            "mujoco_version": mujoco.__version__, "max_relative_change": max(changes), "per_perturbation": changes}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--full", action="store_true", help="also regenerate the 500 s values")
    parser.add_argument("--spread", type=int, default=0, metavar="N", help="re-measure the chaotic spread with N perturbed runs")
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
    spread = measure_spread(args.spread) if args.spread else existing.get("spread", {"max_relative_change": 0.0})
    across = existing.get("measured_across_versions", [])
    cross = 2.0 * max([spread["max_relative_change"]] + [m["max_relative_change"] for m in across])
    document = {
        "about": "RMS metrics of scenarios/paper.yaml, both arms; regenerate with python tests/golden/regenerate.py [--full] [--spread N]",
        "mujoco_version": mujoco.__version__,
        "same_version_relative_tolerance": SAME_VERSION_RELATIVE_TOLERANCE,
        "cross_version_relative_tolerance": round(cross, 4),
        "tolerance_note": "exact (1e-9) on mujoco_version; on another MuJoCo, twice the larger of the chaotic spread and the largest change measured between versions (docstring of tests/golden/regenerate.py)",
        "spread": spread,
        "measured_across_versions": across,
        "overrides": HORIZONS,
        "values": values,
    }
    GOLDEN.write_text(json.dumps(document, indent=2) + "\n")
    print(f"wrote {GOLDEN}: cross-version tolerance {cross:.4f}")


if __name__ == "__main__":
    main()
