#!/usr/bin/env python
"""The disturbance observer's bandwidth margin on each agent's linear nominal loop (docs/laws/dob.md).

Each agent's own nominal model (scipy's exact ZOH at T), its velocities from the paper scenario's
second-order 10 Hz, zeta 0.9 bilinear derivative filters of x and theta (the project's
``SecondOrderDerivativeFilter``), no encoder quantization, no friction, the +/-10 V clip; the
leader (or the in-neighbour's message) steps to 0.05 m at 0.5 s and an input disturbance of
0.5 V comes on at 1 s. Prints, per bandwidth, the largest |theta| (|xdot| for the bare cart)
over the last 2 s of a 16 s run: ~1e-4 settles, ~1e-2 and more is a sustained oscillation
(a limit cycle at the voltage clip). No MuJoCo.

    PYTHONPATH=$PWD python tools/dob_margins.py [--bandwidths 2 3 3.25 3.5 4.5 5 5.5]
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np
import scipy.signal

from mjbench.laws.api import Inputs
from mjbench.laws.build import agent_contexts
from mjbench.laws.dob import DisturbanceObserverLaw
from mjbench.platform.sensors import SecondOrderDerivativeFilter
from mjbench.scenario import load_scenario

REPO = Path(__file__).resolve().parents[1]


def late_peak(context, law, seconds=16.0, d0=0.5, y0=0.05) -> float:
    law.setup(context)
    A, B, C = (np.asarray(m, dtype=float) for m in (context.A, context.B, context.C))
    T = context.period_s
    Ad, Bd, *_ = scipy.signal.cont2discrete((A, B, C, np.zeros((1, 1))), T, method="zoh")
    n = A.shape[0]
    m = n // 2  # positions first, then their rates (x, theta, xdot, thetadot or x, xdot)
    velocity = SecondOrderDerivativeFilter([10.0] * m, 0.9, T, m)
    velocity.reset(np.zeros(m))
    x = np.zeros(n)
    watched = 1  # theta (index 1) for a pendulum cart, xdot (index 1) for the bare cart
    steps, tail, peak = int(round(seconds / T)), int(round(2.0 / T)), 0.0
    for k in range(steps):
        t = k * T
        lead = y0 if t >= 0.5 else 0.0
        measurement = np.concatenate([x[:m], velocity.update(x[:m].copy())])
        inputs = Inputs(t, measurement, () if context.hears_leader else (lead,), lead if context.hears_leader else None)
        u = min(10.0, max(-10.0, law.step(inputs).voltage_v))
        x = Ad @ x + Bd[:, 0] * (u + (d0 if t >= 1.0 else 0.0))
        if not np.all(np.isfinite(x)):
            return math.inf
        if k >= steps - tail:
            peak = max(peak, abs(x[watched]))
    return peak


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--bandwidths", type=float, nargs="+", default=[2.0, 3.0, 3.25, 3.5, 4.5, 5.0, 5.5])
    args = parser.parse_args()
    contexts = agent_contexts(load_scenario(REPO / "scenarios" / "paper.yaml"))
    print("f (Hz)  " + "  ".join(f"{name:>9}" for name in contexts))
    for f in args.bandwidths:
        peaks = [late_peak(context, DisturbanceObserverLaw(bandwidth_hz=f)) for context in contexts.values()]
        print(f"{f:6.2f}  " + "  ".join(f"{p:9.2e}" for p in peaks))


if __name__ == "__main__":
    main()
