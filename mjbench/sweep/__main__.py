"""``python -m mjbench.sweep SWEEP.yaml [...]``: the ``mjbench sweep`` command on its own."""

import sys

from mjbench.sweep.cli import main

if __name__ == "__main__":
    sys.exit(main())
