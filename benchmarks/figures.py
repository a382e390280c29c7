"""Time the PNG figures of a run and of a 2-arm comparison (:mod:`mjbench.io.figures`).

    python benchmarks/figures.py                              # synthetic 500 s series
    python benchmarks/figures.py --series /tmp/figrun/timeseries.npz
    python benchmarks/figures.py --series /tmp/figrun/timeseries.npz --baseline OLD_figures.py

``--series``: a run's timeseries.npz (e.g. from ``mjbench run scenarios/paper.yaml --out
/tmp/figrun``); its metrics.json next to it, when present, gives the events. Without it a
synthetic 500 s, 10 ms series of 3 agents (50,000 samples, switched on at 10 s, with
chattering voltages, a one-sample spike, a bare cart's NaN angle) is used.
``--events``: add a fault window and two monitor events (as in an adverse run).
``--baseline``: another version of figures.py (a file path), timed in the same process on
the same data, to report a ratio. Each case is run ``--repeat`` times after one warm-up
round; the minimum and the median wall time and the minimum CPU time of the process are
printed (on a shared machine the CPU time is the steadier of the two). Measurements, not tests.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from mjbench.sim.metrics import TimeSeries, compute_metrics


def synthetic_series(duration_s: float = 500.0, dt_s: float = 0.01, switch_s: float = 10.0, seed: int = 0) -> TimeSeries:
    """A paper-like 3-agent series: square-wave leader, chattering voltages, a spike, NaN angle."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration_s, dt_s)
    n = t.size
    phase = np.floor(np.maximum(t - 10.0, 0.0) / 70.0)
    command = np.where(t >= 10.0, np.where(phase % 2 == 0, 0.1, -0.1), 0.0)
    y0 = np.zeros(n)
    for k in range(1, n):  # y0' = -y0 + c
        y0[k] = y0[k - 1] + dt_s * (command[k - 1] - y0[k - 1])
    lag = np.array([0.3, 0.6, 0.9])
    y_r = np.stack([np.interp(t - d, t, y0) for d in lag], axis=1)
    y = y_r + 0.005 * np.sin(np.outer(t, [0.7, 0.4, 1.1])) + 0.0005 * rng.standard_normal((n, 3))
    angle = 0.003 * np.sin(np.outer(t, [3.0, 1.0, 4.0])) + 0.0005 * rng.standard_normal((n, 3))
    angle[:, 1] = np.nan  # agent2: a bare cart
    voltage = np.clip(8.0 * np.sign(np.sin(np.outer(t, [40.0, 25.0, 33.0]))) * rng.random((n, 3)), -10.0, 10.0)
    voltage[n // 3, 0] = 10.0  # a one-sample spike
    on = t >= switch_s
    weights = np.where(on[:, None], np.minimum(2.0, 0.05 * np.maximum(t[:, None] - switch_s, 0.0)), 0.0) * [1.0, 0.01, 1.0]
    return TimeSeries(time_s=t, agents=("agent1", "agent2", "agent3"), output_m=y, reference_output_m=y_r,
                      leader_output_m=y0, command_m=command, angle_rad=angle, voltage_v=voltage,
                      weight_norm=weights, adaptation_on=on)


EXTRA_EVENTS = [
    {"time_s": 150.0, "kind": "fault_start", "agent": "agent1/angle", "detail": "sensor_noise"},
    {"time_s": 200.0, "kind": "fault_end", "agent": "agent1/angle", "detail": "sensor_noise"},
    {"time_s": 175.0, "kind": "pendulum_limit", "agent": "agent3", "detail": ""},
    {"time_s": 320.0, "kind": "voltage_saturation", "agent": "agent1", "detail": ""},
]


def load_module(path: str):
    spec = importlib.util.spec_from_file_location("figures_baseline", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def time_cases(cases: dict, repeat: int) -> dict:
    """Wall and CPU times (s) of each case, ``repeat`` rounds after one warm-up round; the
    cases take turns within each round, so a change of the machine's load hits them alike."""
    times = {key: ([], [], len(fn())) for key, fn in cases.items()}  # warm-up: imports, fonts
    for _ in range(repeat):
        for key, fn in cases.items():
            start, cpu = time.perf_counter(), time.process_time()
            fn()
            times[key][0].append(time.perf_counter() - start)
            times[key][1].append(time.process_time() - cpu)
    return times


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--series", help="a run's timeseries.npz (default: a synthetic 500 s series)")
    parser.add_argument("--events", action="store_true", help="add a fault window and monitor events")
    parser.add_argument("--baseline", help="another figures.py to time on the same data (a file path)")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--out", help="folder for the figures (default: a temporary folder)")
    args = parser.parse_args(argv)

    from mjbench.io import figures

    if args.series:
        series = TimeSeries.load(args.series)
        metrics = Path(args.series).with_name("metrics.json")
        events = json.loads(metrics.read_text()).get("events", []) if metrics.is_file() else []
        source = args.series
    else:
        series, events, source = synthetic_series(), [], "synthetic"
    if args.events:
        events = events + EXTRA_EVENTS
    end = float(series.time_s[-1])
    window = (min(10.0, end / 2), end)
    metrics_by_arm = {arm: compute_metrics(series, window) for arm in ("adaptive_off", "adaptive_on")}
    print(f"series: {source}, {series.time_s.size} samples x {len(series.agents)} agents, {len(events)} events")

    versions = {"current": figures}
    if args.baseline:
        versions["baseline"] = load_module(args.baseline)
    with tempfile.TemporaryDirectory() as scratch:
        out = Path(args.out or scratch)
        cases = {}
        for label, module in versions.items():
            def single(module=module, label=label):
                return module.write_figures({"run": series}, out / label / "run", title="paper", w_max=2.0,
                                            events={"run": events})

            def comparison(module=module, label=label):
                files = module.write_figures({"adaptive_off": series, "adaptive_on": series}, out / label / "cmp",
                                             title="paper", w_max=2.0, events={"adaptive_on": events})
                files.append(module.write_rms_bars(metrics_by_arm, out / label / "cmp" / "rms_bars.png", title="paper"))
                return files

            cases[(label, "single run")] = single
            cases[(label, "comparison")] = comparison
        results = time_cases(cases, args.repeat)
    for (label, case), (walls, cpus, count) in results.items():
        print(f"{label:>8} {case:<11} {count} figures: wall min {min(walls):.3f} s, median {statistics.median(walls):.3f} s;"
              f" CPU min {min(cpus):.3f} s (over {args.repeat})")
    if args.baseline:
        for case in ("single run", "comparison"):
            wall = min(results[("baseline", case)][0]) / min(results[("current", case)][0])
            cpu = min(results[("baseline", case)][1]) / min(results[("current", case)][1])
            print(f"speed-up {case}: {wall:.1f}x wall, {cpu:.1f}x CPU (baseline min / current min)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
