"""Run the example law from a script with mjbench's public Python API, beside the thesis law.

    python examples/laws/run_from_python.py [OUT_DIR]

Writes OUT_DIR/pd (the run folder ``mjbench run`` writes) and OUT_DIR/compare (what
``mjbench compare`` writes), and prints agent 3's RMS tracking error for each arm.
"""

import sys
from pathlib import Path

import mjbench.laws as laws

HERE = Path(__file__).resolve().parent
SCENARIO = HERE.parents[1] / "scenarios" / "paper.yaml"


def main(out: Path) -> None:
    laws.load_plugin(HERE / "pd_consensus.py")
    PDConsensus = laws.get_law("pd_consensus")
    short = ["duration=40"]
    result = laws.run(SCENARIO, law=PDConsensus(integral_gain=-5.0), out=out / "pd", overrides=short)
    print(f"pd_consensus alone: agent3 RMS(y - y0) = {result.metrics['agents']['agent3']['rms_tracking_error_m'] * 100:.3f} cm")
    arms = laws.compare(SCENARIO, arms="adaptive_off,adaptive_on,pd_consensus:integral_gain=-5", out=out / "compare",
                        overrides=short)
    for label, run in arms.items():
        print(f"{label:>32}: agent3 RMS(y - y0) = {run.metrics['agents']['agent3']['rms_tracking_error_m'] * 100:.3f} cm")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("runs/example_laws"))
