"""Calibrate the bare cart of the paper scenario to a log of a plant with other friction.

Uses only mjbench's public calibration API (docs/calibration.md, "From Python"):

    python examples/calibration/calibrate_a_simulated_cart.py [OUT_DIR]

The "hardware" here is the paper plant with agent2's friction and cable changed; the fit
starts from the scenario's values and writes OUT_DIR/calibration.json, fitted.yaml, figures.
"""

import sys
from pathlib import Path

from mjbench.calibrate import calibrate, default_keys, excitation_profile, simulate_profile, write_calibration
from mjbench.scenario import load_scenario

REPO = Path(__file__).resolve().parents[2]

scenario = load_scenario(REPO / "scenarios" / "paper.yaml")
hardware = load_scenario(REPO / "scenarios" / "paper.yaml", [
    "uncertainty.carts.agent2.friction.coulomb_n=0.7",
    "uncertainty.carts.agent2.friction.static_n=1.1",
    "uncertainty.carts.agent2.friction.stribeck_velocity_m_s=0.02",
    "uncertainty.carts.agent2.cable.stiffness_n_per_m=1.0",
])

log = simulate_profile(hardware, excitation_profile(scenario), noise_position_m=5e-6)
result = calibrate(scenario, log, default_keys(["agent2"]), max_segments=40, progress=print)
out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("runs") / "calibration_example"
write_calibration(result, out)
for combination in result.combinations:
    print(f"{combination.name}: {combination.value:.4g} [{combination.ci95[0]:.4g}, {combination.ci95[1]:.4g}]")
print("warnings:", result.warnings or "none")
print(f"wrote {out}")
