"""Run the mjbench benchmark (same as ``mjbench bench``); see docs/performance.md.

    python benchmarks/bench.py --out benchmarks/results/bench.json --plot docs/images/bench_scaling.png
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from mjbench.bench import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
