"""The figures of a run and of a comparison (thesis Figs. 2.4-2.10, RMS bars) and compare's per-arm logs."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
from PIL import Image

from mjbench.io.figures import _on_intervals, write_figures, write_rms_bars
from mjbench.io.replay import read_log
from mjbench.sim.metrics import TimeSeries, compute_metrics

REPO = Path(__file__).resolve().parents[1]
FIGURES = ("tracking", "reference_agent1", "reference_agent2", "reference_agent3", "angles", "voltages", "weight_norms")


def synthetic(switch_s: float | None, n: int = 2001) -> TimeSeries:
    t = np.linspace(0.0, 20.0, n)
    y0 = np.where(t >= 5.0, 0.1 * (1 - np.exp(-(t - 5.0))), 0.0)
    wiggle = 0.01 * np.sin(np.outer(t, [3.0, 1.0, 5.0]))
    on = np.zeros(n, dtype=bool) if switch_s is None else t >= switch_s
    angle = 0.004 * np.cos(np.outer(t, [2.0, 1.0, 4.0]))
    angle[:, 1] = np.nan  # agent2: a bare cart
    return TimeSeries(
        time_s=t,
        agents=("agent1", "agent2", "agent3"),
        output_m=y0[:, None] + wiggle,
        reference_output_m=np.repeat(y0[:, None], 3, axis=1),
        leader_output_m=y0,
        command_m=np.where(t >= 5.0, 0.1, 0.0),
        angle_rad=angle,
        voltage_v=10 * np.tanh(wiggle * 50),
        weight_norm=np.where(on[:, None], np.minimum(2.0, 0.3 * np.maximum(t[:, None] - (switch_s or 0.0), 0.0)), 0.0) * [1, 0.01, 1],
        adaptation_on=on,
    )


def test_adaptation_intervals_and_switch_instants():
    assert _on_intervals(synthetic(None)) == ([], [])
    intervals, switches = _on_intervals(synthetic(10.0))
    assert intervals == [(10.0, 20.0)] and switches == [10.0]
    intervals, switches = _on_intervals(synthetic(0.0))
    assert intervals == [(0.0, 20.0)] and switches == []  # on from the start: shaded, no switch line


def test_run_and_comparison_figures_are_written_one_column_per_arm(tmp_path):
    single = write_figures({"run": synthetic(10.0)}, tmp_path / "run", title="test", w_max=2.0)
    assert [p.stem for p in single] == list(FIGURES)
    both = write_figures({"adaptive_off": synthetic(None), "adaptive_on": synthetic(10.0)}, tmp_path / "cmp", title="test", w_max=2.0)
    assert [p.stem for p in both] == list(FIGURES)
    for one, two in zip(single, both):
        with Image.open(one) as a, Image.open(two) as b:
            assert a.format == b.format == "PNG"
            assert b.size[0] > 1.6 * a.size[0] and a.size[1] == b.size[1]  # a second column, same rows
            assert a.size[0] * a.size[1] < 1.2e6  # paper-sized, not huge
        assert one.stat().st_size < 300_000
    window = (5.0, 20.0)
    metrics = {"adaptive_off": compute_metrics(synthetic(None), window), "adaptive_on": compute_metrics(synthetic(10.0), window)}
    bars = write_rms_bars(metrics, tmp_path / "cmp" / "rms_bars.png", title="test")
    with Image.open(bars) as image:
        assert image.format == "PNG" and image.size[0] > image.size[1]


def test_compare_logs_each_arm_and_draws_both_arms_and_the_rms_bars(tmp_path):
    out = tmp_path / "cmp"
    result = subprocess.run(
        [sys.executable, "-m", "mjbench.cli", "compare", "scenarios/paper.yaml", "--out", str(out),
         "--set", "duration=5", "--set", "analysis.window_start_s=1", "--set", "adaptation.switch_time_s=2"],
        cwd=REPO, capture_output=True, text=True,
    )
    assert result.returncode == 0, result.stderr
    comparison = json.loads((out / "comparison.json").read_text())
    for arm in ("adaptive_off", "adaptive_on"):
        log = read_log(out / arm / "run.mcap")
        assert log.finalized and log.end["state"] == "completed"
        assert log.metrics()["agents"] == comparison["arms"][arm]["agents"]
        for name in FIGURES:
            assert (out / arm / "figures" / f"{name}.png").is_file()
    on = read_log(out / "adaptive_on" / "run.mcap")
    assert [e["time_s"] for e in on.events if e["kind"] == "adaptation_on"] == [2.0]
    assert not any(e["kind"] == "adaptation_on" for e in read_log(out / "adaptive_off" / "run.mcap").events)
    for name in (*FIGURES, "rms_bars"):
        assert (out / "figures" / f"{name}.png").read_bytes()[:4] == b"\x89PNG"
    with Image.open(out / "figures" / "tracking.png") as both, Image.open(out / "adaptive_on" / "figures" / "tracking.png") as one:
        assert both.size[0] > 1.6 * one.size[0]


def test_fault_windows_pair_starts_and_ends_per_fault_and_target():
    from mjbench.io.figures import fault_windows

    events = [
        {"time_s": 2.0, "kind": "fault_start", "agent": "agent1/angle", "detail": "sensor_noise"},
        {"time_s": 3.0, "kind": "fault_start", "agent": "agent2->agent3", "detail": "link_loss"},
        {"time_s": 4.0, "kind": "pendulum_limit", "agent": "agent3", "detail": ""},
        {"time_s": 6.0, "kind": "fault_end", "agent": "agent1/angle", "detail": "sensor_noise"},
        {"time_s": 7.0, "kind": "fault_start", "agent": "agent1/angle", "detail": "sensor_bias"},
    ]
    assert fault_windows(events, 20.0) == [
        (2.0, 6.0, "agent1", "sensor_noise agent1/angle"),
        (3.0, 20.0, "agent3", "link_loss agent2->agent3"),  # a link fault acts on its receiver; open: to the end
        (7.0, 20.0, "agent1", "sensor_bias agent1/angle"),
    ]


def test_a_fault_window_is_shaded_on_its_agents_rows_only(tmp_path):
    series = synthetic(None)
    events = [{"time_s": 8.0, "kind": "fault_start", "agent": "agent3", "detail": "actuator_gain"},
              {"time_s": 14.0, "kind": "fault_end", "agent": "agent3", "detail": "actuator_gain"}]
    plain = write_figures({"run": series}, tmp_path / "plain", title="t")
    marked = write_figures({"run": series}, tmp_path / "marked", title="t", events={"run": events})
    a = np.asarray(Image.open(plain[0]).convert("RGB"), dtype=int)  # tracking.png: rows agent1, 2, 3
    b = np.asarray(Image.open(marked[0]).convert("RGB"), dtype=int)
    changed = np.abs(a - b).sum(axis=2) > 30
    rows = np.nonzero(changed.any(axis=1))[0]
    height = a.shape[0]
    plot_rows = rows[rows < 0.85 * height]  # leave out the legend at the bottom
    assert plot_rows.size and plot_rows.min() > 0.55 * height  # only the third (agent3) panel changed
