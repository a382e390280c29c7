"""The figures of a run and of a comparison (thesis Figs. 2.4-2.10, RMS bars) and compare's per-arm logs."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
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


# --- envelope decimation (mjbench.io.decimate) and the lines the figures actually draw ---

from mjbench.io import figures as figures_module  # noqa: E402
from mjbench.io.decimate import envelope, envelope_indices  # noqa: E402

LONG = 50_001  # a 500 s run recorded every 10 ms
SPIKE = 31_337  # index of a one-sample spike in the long series' agent1 voltage


def _brute_force_columns(t, columns):
    """Each sample's column by the definition, one sample at a time (independent of the vectorized code)."""
    t0, t1 = float(t[0]), float(t[-1])
    out = []
    for value in t:
        c = int(math.floor((float(value) - t0) * columns / (t1 - t0)))
        out.append(min(max(c, 0), columns - 1))
    return out


def test_envelope_keeps_min_and_max_of_every_column_exactly_for_random_data():
    rng = np.random.default_rng(7)
    t = np.cumsum(rng.uniform(0.005, 0.015, LONG))  # uneven sampling
    y = rng.standard_normal(LONG)
    columns = 333
    keep = envelope_indices(t, y, columns)
    assert np.all(np.diff(keep) > 0) and keep[0] == 0 and keep[-1] == LONG - 1  # time order, ends kept
    assert keep.size <= 4 * columns and keep.size < LONG / 10
    kept = set(keep.tolist())
    lows, highs, kept_low, kept_high = {}, {}, {}, {}
    for k, c in enumerate(_brute_force_columns(t, columns)):
        lows[c], highs[c] = min(lows.get(c, math.inf), y[k]), max(highs.get(c, -math.inf), y[k])
        if k in kept:
            kept_low[c], kept_high[c] = min(kept_low.get(c, math.inf), y[k]), max(kept_high.get(c, -math.inf), y[k])
    assert kept_low == lows and kept_high == highs  # exactly the same extremes in every column
    t_out, y_out = envelope(t, y, columns)
    np.testing.assert_array_equal(t_out, t[keep])
    np.testing.assert_array_equal(y_out, y[keep])  # original samples, never averaged


def test_envelope_keeps_a_one_sample_spike():
    t = np.linspace(0.0, 500.0, LONG)
    y = np.sin(t)
    y[SPIKE] = 7.5
    y[SPIKE + 5000] = -7.5
    keep = envelope_indices(t, y, 450)
    assert SPIKE in keep and SPIKE + 5000 in keep
    assert np.max(y[keep]) == 7.5 and np.min(y[keep]) == -7.5


def test_envelope_keeps_every_sample_near_an_event_verbatim():
    t = np.linspace(0.0, 500.0, LONG)
    y = np.random.default_rng(1).standard_normal(LONG)
    columns, event = 400, 123.456
    keep = envelope_indices(t, y, columns, keep_times=[event], keep_columns=3)
    width = 3 * 500.0 / columns  # 3 columns' time
    near = np.flatnonzero(np.abs(t - event) <= width)
    assert near.size > 200 and np.isin(near, keep).all()
    away = np.flatnonzero(np.abs(t - 400.0) <= width)  # no event there: decimated
    assert np.isin(away, keep).sum() < away.size / 5


def test_envelope_returns_a_short_series_unchanged():
    t = np.linspace(0.0, 20.0, 300)
    y = np.cos(t)
    y[40:60] = np.nan
    np.testing.assert_array_equal(envelope_indices(t, y, 400), np.arange(300))
    t_out, y_out = envelope(t, y, 400)
    np.testing.assert_array_equal(t_out, t)
    np.testing.assert_array_equal(y_out, y)  # NaN included, in place
    assert envelope_indices(t[:1], y[:1], 10).tolist() == [0]
    assert envelope_indices(t[:0], y[:0], 10).tolist() == []


def test_envelope_keeps_nan_gaps_where_they_were():
    t = np.linspace(0.0, 500.0, LONG)
    y = np.sin(0.3 * t)
    y[1_000:3_000] = np.nan  # a long gap
    y[20_000] = np.nan  # a one-sample gap
    y[-500:] = np.nan  # the series ends non-finite
    keep = envelope_indices(t, y, 300)
    assert {999, 1_000, 3_000, 19_999, 20_000, 20_001, LONG - 501, LONG - 500}.issubset(keep.tolist())
    for a, b in zip(keep[:-1], keep[1:]):  # a drawn segment never bridges a NaN of the full series
        if np.isfinite(y[a]) and np.isfinite(y[b]):
            assert np.isfinite(y[a:b + 1]).all(), (a, b)
    finite = np.isfinite(y[keep])
    runs = np.count_nonzero(finite[1:] & ~finite[:-1]) + finite[0]
    assert runs == 3  # before the gap, between the gaps, after the one-sample gap
    nan = np.full(LONG, np.nan)  # a bare cart's angle: nothing to draw
    assert np.isnan(nan[envelope_indices(t, nan, 300)]).all()


def long_series() -> TimeSeries:
    series = synthetic(None, n=LONG)
    series.time_s[:] = np.linspace(0.0, 500.0, LONG)
    series.adaptation_on[:] = series.time_s >= 100.0
    series.voltage_v[SPIKE, 0] = 9.5  # well above the rest of agent1's voltage (|u| < 4.7 V)
    return series


FAULT = [{"time_s": 200.0, "kind": "fault_start", "agent": "agent1", "detail": "actuator_gain"},
         {"time_s": 260.0, "kind": "fault_end", "agent": "agent1", "detail": "actuator_gain"}]


@pytest.fixture(scope="module")
def drawn(tmp_path_factory):
    """The figures of a 50,001-sample run with a spike and a fault, as matplotlib figures."""
    captured = {}
    previous = figures_module._ON_FIGURE
    figures_module._ON_FIGURE = lambda path, figure: captured.__setitem__(path.stem, figure)
    try:
        series = long_series()
        write_figures({"run": series}, tmp_path_factory.mktemp("long"), title="long", w_max=2.0, events={"run": FAULT})
    finally:
        figures_module._ON_FIGURE = previous
    return series, captured


def _data_line(ax, color):
    lines = [line for line in ax.get_lines() if line.get_color() == color and len(line.get_xdata()) > 10]
    assert len(lines) == 1
    return np.asarray(lines[0].get_xdata()), np.asarray(lines[0].get_ydata())


def test_the_drawn_voltage_line_is_decimated_and_keeps_the_spike(drawn):
    series, captured = drawn
    ax = captured["voltages"].axes[0]  # agent1
    x, y = _data_line(ax, figures_module.AGENT_COLORS[0])
    assert y.size < LONG / 5  # decimated
    assert figures_module._columns(ax) >= ax.bbox.width  # at least one column per pixel
    assert np.max(y) == 9.5 and x[np.argmax(y)] == series.time_s[SPIKE]
    raw = series.voltage_v[:, 0]
    k = np.searchsorted(series.time_s, x)
    np.testing.assert_array_equal(series.time_s[k], x)  # only original samples ...
    np.testing.assert_array_equal(raw[k], y)  # ... with their original values
    assert np.min(y) == np.min(raw) and np.max(y) == np.max(raw)


def test_the_drawn_lines_keep_the_raw_samples_at_a_fault_and_at_the_switch_on(drawn):
    series, captured = drawn
    t = series.time_s
    column = (t[-1] - t[0]) / (captured["tracking"].axes[0].bbox.width)  # one pixel column, s
    for name, ax_index, signal in (("voltages", 0, series.voltage_v[:, 0]), ("tracking", 0, 100 * series.output_m[:, 0])):
        ax = captured[name].axes[ax_index]
        x, y = _data_line(ax, figures_module.AGENT_COLORS[0])
        for instant in (100.0, 200.0, 260.0):  # switch-on, fault start, fault end (agent1)
            near = np.flatnonzero(np.abs(t - instant) <= 2 * column)
            assert near.size > 50
            assert np.isin(t[near], x).all(), (name, instant)
            np.testing.assert_allclose(y[np.isin(x, t[near])], signal[near], rtol=0, atol=0)
    # the fault acts on agent1 only: agent3's line is decimated at the fault start
    x, _ = _data_line(captured["voltages"].axes[2], figures_module.AGENT_COLORS[2])
    near = np.flatnonzero(np.abs(t - 200.0) <= 2 * column)
    assert np.isin(t[near], x).sum() < near.size / 2


def test_a_short_series_is_drawn_whole_and_nan_still_breaks_lines(tmp_path, monkeypatch):
    captured = {}
    monkeypatch.setattr(figures_module, "_ON_FIGURE", lambda path, figure: captured.__setitem__(path.stem, figure))
    series = synthetic(10.0)  # 2001 samples: fewer than the columns of a panel
    series.angle_rad[500:700, 0] = np.nan
    write_figures({"run": series}, tmp_path, title="short", w_max=2.0)
    x, y = _data_line(captured["tracking"].axes[0], figures_module.AGENT_COLORS[0])
    np.testing.assert_array_equal(x, series.time_s)
    np.testing.assert_array_equal(y, 100 * series.output_m[:, 0])
    angles = captured["angles"]
    assert len(angles.axes) == 2  # agent2 (bare cart, all NaN) has no row, as before
    _, theta = _data_line(angles.axes[0], figures_module.AGENT_COLORS[0])
    assert np.isnan(theta[500:700]).all() and np.isfinite(theta[:500]).all()


def test_the_fixed_layout_keeps_titles_labels_and_legend_apart(drawn):
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    _, captured = drawn
    for name, figure in captured.items():
        FigureCanvasAgg(figure)
        renderer = figure.canvas.get_renderer()
        figure.draw(renderer)
        box = figure.bbox
        legend = figure.legends[0].get_window_extent(renderer)
        for ax in figure.axes:
            tight = ax.get_tightbbox(renderer)
            assert tight.x0 >= -1 and tight.x1 <= box.x1 + 1 and tight.y0 >= -1 and tight.y1 <= box.y1 + 1, name
            assert not tight.overlaps(legend) or tight.y0 >= legend.y1 - 1, name  # legend below every panel
        suptitle = figure._suptitle.get_window_extent(renderer)
        assert suptitle.y1 <= box.y1 + 1, name
        for ax in figure.axes:
            if ax.get_title():
                assert ax.title.get_window_extent(renderer).y1 <= suptitle.y0 + 1, name  # no overlap


def test_the_safety_filters_episodes_are_shaded_on_their_agents_rows_only(tmp_path):
    from mjbench.io.report import figure_events

    series = synthetic(None)
    metrics = {"events": [], "safety_filter": {"episodes": [
        {"agent": "agent1", "start_s": 5.0, "end_s": 9.0, "constraint": "right_stop"}]}}
    events = figure_events(metrics)
    assert events == [{"kind": "safety_filter_episode", "time_s": 5.0, "end_s": 9.0, "agent": "agent1",
                       "detail": "right_stop"}]
    plain = write_figures({"run": series}, tmp_path / "plain", title="t")
    marked = write_figures({"run": series}, tmp_path / "marked", title="t", events={"run": events})
    a = np.asarray(Image.open(plain[0]).convert("RGB"), dtype=int)
    b = np.asarray(Image.open(marked[0]).convert("RGB"), dtype=int)
    changed = np.abs(a - b).sum(axis=2) > 30
    rows = np.nonzero(changed.any(axis=1))[0]
    height = a.shape[0]
    plot_rows = rows[rows < 0.85 * height]
    assert plot_rows.size and plot_rows.max() < 0.45 * height  # only the first (agent1) panel changed
    assert figure_events({"events": []}) == []


def test_figures_drawn_in_two_processes_are_the_files_drawn_in_one(tmp_path):
    """write_figures(jobs=2) forks a helper for half the figures: the same PNG bytes; a helper
    that fails is an error naming its figures, not a missing file."""
    from mjbench.io import figures as F
    from mjbench.runner import run_scenario
    from mjbench.scenario import load_scenario

    series = run_scenario(load_scenario(REPO / "scenarios" / "paper.yaml", ["duration=12"]), progress=False).series
    one = F.write_figures({"run": series}, tmp_path / "one", title="t", w_max=2.0, jobs=1)
    two = F.write_figures({"run": series}, tmp_path / "two", title="t", w_max=2.0, jobs=2)
    assert [p.name for p in one] == [p.name for p in two] == [f"{s}.png" for s in F.figure_stems({"run": series})]
    for a, b in zip(one, two):
        assert a.read_bytes() == b.read_bytes(), a.name
    tasks = F.figure_tasks({"run": series}, tmp_path / "bad", title="t")

    def broken():
        raise ValueError("no ink")

    tasks[1] = (tasks[1][0], broken)  # the helper's first figure (round-robin: tasks 1, 3, ...)
    with pytest.raises(RuntimeError, match=tasks[1][0].name):
        F.draw_figures(tasks, jobs=2)
