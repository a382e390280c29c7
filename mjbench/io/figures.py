"""PNG figures of a run or a comparison, mirroring the thesis' Figs. 2.4-2.10 (matplotlib, Agg).

Every figure has one column per arm (a single run: one column; ``mjbench compare``:
adaptation off | on) and one row per agent; positions in cm, angles in degrees, time in s.
Where the adaptive augmentation is on the axes are shaded green and the instant it was
switched on is a dotted green line (the thesis shaded its manual activation interval).
A fault's active window is shaded red (hatched) on the rows of the agent it acts on (the
receiver, for a link fault), and the run monitor's events (pendulum past its limit, a
contact, long saturation, a non-finite state, a MuJoCo warning) are red triangles at the
top of the agent's panels (events of the whole plant on every panel).

==========================  =========================================================
file                         content (thesis figure)
==========================  =========================================================
``tracking.png``             y_i against the leader's y0 (Fig. 2.4)
``reference_NAME.png``       y_i against its reference model y_ri, and y~_i = y_i - y_ri
                             (Figs. 2.5, 2.6, 2.7 for agents 1, 2, 3)
``angles.png``               pendulum angles theta_i (Fig. 2.8)
``voltages.png``             motor voltages u_i with the +/-10 V limit (Fig. 2.9)
``weight_norms.png``         ||What_i|| with the W_max line (Fig. 2.10); only for laws with
                             adaptive weights
``law_fields.png``           every scalar field a law other than the thesis' declares
                             (:attr:`mjbench.laws.Law.fields`), one row per agent and field
``rms_bars.png``             (comparison only) RMS values per agent, off vs on
==========================  =========================================================

Speed: a 500 s run has 50,001 samples per signal. Every line is reduced before it is drawn
by an envelope decimation (:func:`mjbench.io.decimate.envelope_indices`): per column, half a
pixel of its axes wide (``OVERSAMPLE``), the first, last, smallest and largest sample, so
chattering bands and one-sample spikes look as before, plus every raw sample within 3 pixel
columns' time (``KEEP_COLUMNS``) of the instants the panel marks (adaptation switch-on/off,
fault window starts and ends, monitor events) and both ends of every NaN run (NaN still
breaks a line). The layout is fixed (margins in inches, :func:`_grid` and :func:`_finish`)
rather than matplotlib's constrained layout, which measured about half of the time and draws
each figure twice. ``docs/performance.md`` ("Figures") has the measurements.
"""

from __future__ import annotations

import math
from functools import partial
from pathlib import Path

import numpy as np

from mjbench.adverse.kinds import FAILURE_KINDS
from mjbench.io.decimate import envelope_indices
from mjbench.sim.metrics import TimeSeries

ARM_TITLES = {"adaptive_off": "adaptation off", "adaptive_on": "adaptation on"}
ON_COLOR = "#2ca02c"
OFF_COLOR = "#7f7f7f"
AGENT_COLORS = ("#1f77b4", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#17becf")
DPI = 100
CM = 100.0
DEG = 180.0 / math.pi


def _pyplot():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    plt.rcParams.update(
        {
            "font.size": 9,
            "axes.titlesize": 9,
            "axes.labelsize": 9,
            "legend.fontsize": 8,
            "xtick.labelsize": 8,
            "ytick.labelsize": 8,
            "axes.grid": True,
            "grid.alpha": 0.3,
            "path.simplify": True,
            "agg.path.chunksize": 20000,
        }
    )
    return plt


def _on_intervals(series: TimeSeries) -> tuple[list[tuple[float, float]], list[float]]:
    """Intervals where adaptation is on, and the instants it was switched on (after t = 0)."""
    on = np.asarray(series.adaptation_on, dtype=bool)
    t = series.time_s
    intervals, switches = [], []
    if not on.size:
        return intervals, switches
    edges = np.flatnonzero(np.diff(on.astype(int)))
    starts = [0] if on[0] else []
    starts += [k + 1 for k in edges if on[k + 1]]
    for start in starts:
        later = [k for k in edges if k >= start and not on[k + 1]]
        stop = later[0] + 1 if later else on.size - 1
        intervals.append((float(t[start]), float(t[stop])))
        if start > 0:
            switches.append(float(t[start]))
    return intervals, switches


# Decimation columns per pixel column. With 1, a chattering band drawn from 4 samples a pixel
# shows lighter antialiased streaks (1.6-2.6 % of a voltages figure's pixels differ visibly from
# the full line's), with 2 0.1-0.8 %, with 4 0.03-0.3 %; a chattering line's drawing time grows
# with its samples (32, 70, 122 ms per line for 1, 2, 4; 232 ms for all 50,000).
OVERSAMPLE = 2
KEEP_COLUMNS = 3.0 * OVERSAMPLE  # raw samples kept within 3 pixel columns' time of a marked instant
PNG_COMPRESS_LEVEL = 3  # zlib level of the PNGs: 25 ms a figure against 45 ms at PIL's default 6, 4 % larger
_ON_FIGURE = None  # test hook: called as _ON_FIGURE(path, figure) just before a figure is saved


def _columns(ax) -> int:
    """The decimation columns of an axes: ``OVERSAMPLE`` times its width in pixels at the
    figure's DPI (its position is fixed by :func:`_grid` before anything is drawn)."""
    figure = ax.get_figure()
    return OVERSAMPLE * max(1, math.ceil(ax.get_position().width * figure.get_figwidth() * figure.dpi))


def _plot(ax, t, y, instants=(), **kw):
    """``ax.plot(t, y, **kw)`` of the envelope decimation of (t, y) to the axes' pixel columns,
    keeping the raw samples around ``instants`` (s); short series are drawn whole."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.size:
        keep = envelope_indices(t, y, _columns(ax), keep_times=instants, keep_columns=KEEP_COLUMNS)
        t, y = t[keep], y[keep]
    return ax.plot(t, y, **kw)


def _instants(series: TimeSeries, events, agent: str) -> list[float]:
    """The instants marked on ``agent``'s panels: adaptation switch-on/off, the starts and
    ends of the fault windows acting on it, and its (and the whole plant's) monitor events."""
    end = float(series.time_s[-1]) if series.time_s.size else 0.0
    intervals, switches = _on_intervals(series)
    out = set(switches)
    out.update(b for _, b in intervals if b < end)
    for a, b, who, _ in fault_windows(events, end):
        if who == agent:
            out.update((a, b))
    out.update(t for t, agents in _monitor_events(events) if agent in agents or not agents)
    return sorted(out)


def _shade(ax, series: TimeSeries) -> None:
    intervals, switches = _on_intervals(series)
    for a, b in intervals:
        ax.axvspan(a, b, color=ON_COLOR, alpha=0.08, lw=0, zorder=0)
    for s in switches:
        ax.axvline(s, color=ON_COLOR, ls=":", lw=1.2, zorder=1)


FAULT_COLOR = "#d62728"
SAFETY_COLOR = "#9467bd"


def safety_windows(events) -> list[tuple[float, float, str]]:
    """(start, end, agent) of every episode of the safety filter's action: the
    ``safety_filter_episode`` entries :func:`mjbench.io.report.figure_events` adds to a run's events."""
    return [(float(e["time_s"]), float(e["end_s"]), str(e.get("agent", ""))) for e in events or ()
            if e.get("kind") == "safety_filter_episode"]


def _fault_agent(target: str) -> str:
    """The agent a fault acts on: ``agent1/angle`` -> agent1, ``agent2->agent3`` -> agent3."""
    return target.split("->")[-1].split("/")[0]


def fault_windows(events, end_s: float) -> list[tuple[float, float, str, str]]:
    """(start, end, agent, label) of every fault window in a run's events (metrics.json
    dicts); a fault still active at the end of the run ends at ``end_s``."""
    windows, open_at = [], {}
    for e in events or ():
        key = (e.get("detail", ""), e.get("agent", ""))
        if e.get("kind") == "fault_start":
            open_at[key] = float(e["time_s"])
        elif e.get("kind") == "fault_end" and key in open_at:
            windows.append((open_at.pop(key), float(e["time_s"]), _fault_agent(key[1]), f"{key[0]} {key[1]}"))
    windows += [(t, end_s, _fault_agent(key[1]), f"{key[0]} {key[1]}") for key, t in open_at.items()]
    return sorted(windows)


def _monitor_events(events) -> list[tuple[float, set[str]]]:
    """(time, agents) of the run monitor's events; a cart contact names both carts."""
    out = []
    for e in events or ():
        if e.get("kind") in FAILURE_KINDS:
            agents = set(str(e.get("agent", "")).split("+")) - {""}
            out.append((float(e["time_s"]), agents))
    return out


def _mark(ax, series: TimeSeries, events, agent: str) -> None:
    """Shade the faults acting on ``agent`` and mark its (and the whole plant's) monitor events."""
    end = float(series.time_s[-1]) if series.time_s.size else 0.0
    for a, b, who, _ in fault_windows(events, end):
        if who == agent:
            ax.axvspan(a, b, facecolor=FAULT_COLOR, alpha=0.07, hatch="///", edgecolor=FAULT_COLOR, lw=0, zorder=0)
    for a, b, who in safety_windows(events):
        if who == agent:
            ax.axvspan(a, b, facecolor=SAFETY_COLOR, alpha=0.18, lw=0, zorder=0)
    times = [t for t, agents in _monitor_events(events) if agent in agents or not agents]
    if times:
        ax.plot(times, [0.97] * len(times), ls="none", marker="v", ms=4, color=FAULT_COLOR,
                transform=ax.get_xaxis_transform(), clip_on=False, zorder=3)


def _event_handles(events_by_arm: dict) -> list:
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    handles = []
    if any(fault_windows(events, 0.0) for events in events_by_arm.values()):
        handles.append(Patch(facecolor=FAULT_COLOR, alpha=0.25, hatch="///", edgecolor=FAULT_COLOR,
                             label="a fault acts on this agent"))
    if any(safety_windows(events) for events in events_by_arm.values()):
        handles.append(Patch(facecolor=SAFETY_COLOR, alpha=0.35, label="safety filter acting"))
    if any(_monitor_events(events) for events in events_by_arm.values()):
        handles.append(Line2D([], [], ls="none", marker="v", ms=4, color=FAULT_COLOR, label="run event (metrics.json)"))
    return handles


def _shading_handles(arms: dict) -> list:
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    handles = []
    on_any = any(np.any(s.adaptation_on) for s in arms.values())
    switched = any(_on_intervals(s)[1] for s in arms.values())
    if on_any:
        handles.append(Patch(color=ON_COLOR, alpha=0.2, label="adaptation on"))
    if switched:
        times = sorted({round(t, 3) for s in arms.values() for t in _on_intervals(s)[1]})
        handles.append(Line2D([], [], color=ON_COLOR, ls=":", lw=1.2, label="switched on at t = " + ", ".join(f"{t:g}" for t in times) + " s"))
    return handles


def _column_titles(arms: dict) -> list[str]:
    titles = []
    for arm, series in arms.items():
        intervals, switches = _on_intervals(series)
        if arm in ARM_TITLES:
            titles.append(ARM_TITLES[arm] + (f" (switched on at t = {switches[0]:g} s)" if switches else ""))
            continue
        law = getattr(series, "law", "thesis")
        prefix = "" if law == "thesis" else (f"{law}" if arm in ("run", law) else f"{arm} ({law})")
        if prefix and not intervals:
            titles.append(prefix)
            continue
        prefix = f"{prefix}: " if prefix else ""
        if not intervals:
            titles.append("adaptation off")
        elif switches:
            titles.append(f"{prefix}adaptation switched on at t = {switches[0]:g} s")
        else:
            titles.append(f"{prefix}adaptation on")
    return titles


# The fixed layout, in inches (constrained layout measured about half of the figures' time).
LEFT_IN = 0.95  # two-line y label and tick labels
RIGHT_IN = 0.15
WSPACE_IN = 0.18  # between columns (inner y tick labels are hidden: sharey by row)
TOP_IN = 0.52  # suptitle and the column titles
HSPACE_IN = 0.12  # between rows (inner x tick labels are hidden: sharex)
XAXIS_IN = 0.45  # x tick labels and the x label of the bottom row
LEGEND_ROW_IN = 0.21
LEGEND_PAD_IN = 0.06


def _grid(plt, rows: int, columns: int, title: str, row_height: float = 1.9):
    width, height = 4.0 * columns + 1.6, row_height * rows + 1.4
    figure, axes = plt.subplots(rows, columns, figsize=(width, height), sharex=True, sharey="row", squeeze=False, dpi=DPI)
    panel = (width - LEFT_IN - RIGHT_IN - (columns - 1) * WSPACE_IN) / columns
    figure.subplots_adjust(left=LEFT_IN / width, right=1.0 - RIGHT_IN / width, wspace=WSPACE_IN / panel)
    figure.suptitle(title, fontsize=10, y=1.0 - 0.08 / height, va="top")
    return figure, axes


def _place_vertically(figure, rows: int, legend_rows: int) -> None:
    """Bottom margin for the x axis and ``legend_rows`` legend rows, top margin for the titles."""
    height = figure.get_figheight()
    bottom = XAXIS_IN + (legend_rows * LEGEND_ROW_IN + LEGEND_PAD_IN if legend_rows else 0.0)
    panel = (height - TOP_IN - bottom - (rows - 1) * HSPACE_IN) / rows
    figure.subplots_adjust(bottom=bottom / height, top=1.0 - TOP_IN / height, hspace=HSPACE_IN / panel)


def _save(plt, figure, path: Path) -> Path:
    """Write ``figure`` to ``path`` atomically (a temporary file, then a rename) and close it."""
    if _ON_FIGURE is not None:
        _ON_FIGURE(path, figure)
    return save_figure(figure, path, dpi=DPI)


def save_figure(figure, path: Path, dpi: int = DPI) -> Path:
    """Write a matplotlib ``figure`` to the PNG ``path`` atomically (a temporary file beside it,
    then a rename: an interrupted write never leaves half a file) and close the figure."""
    import matplotlib.pyplot as plt

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_name(f".{path.stem}.tmp.png")
    figure.savefig(temporary, dpi=dpi, pil_kwargs={"compress_level": PNG_COMPRESS_LEVEL})
    plt.close(figure)
    temporary.replace(path)
    return path


def _finish(plt, figure, axes, arms: dict, handles: list, path: Path, events: dict | None = None) -> Path:
    for column, text in enumerate(_column_titles(arms)):
        axes[0, column].set_title(text)
    for ax in axes[-1, :]:
        ax.set_xlabel("time t [s]")
    handles = handles + _shading_handles(arms) + _event_handles(events or {})
    legend_rows = 0
    if handles:
        per_row = 3 if len(arms) == 1 else 4 * len(arms) - 2
        ncol = min(len(handles), per_row)
        legend_rows = math.ceil(len(handles) / ncol)
        figure.legend(handles=handles, loc="lower center", bbox_to_anchor=(0.5, LEGEND_PAD_IN / figure.get_figheight()),
                      ncol=ncol, frameon=False, borderaxespad=0.0, borderpad=0.0)
    _place_vertically(figure, axes.shape[0], legend_rows)
    return _save(plt, figure, path)


def _line(color, label, **kw):
    from matplotlib.lines import Line2D

    return Line2D([], [], color=color, label=label, **kw)


def tracking_figure(plt, arms: dict, path: Path, title: str, events: dict | None = None) -> Path:
    """Fig. 2.4: every agent's output against the leader."""
    first = next(iter(arms.values()))
    names = first.agents
    figure, axes = _grid(plt, len(names), len(arms), f"{title}: agent outputs and the leader (cf. thesis Fig. 2.4)")
    events = events or {}
    for column, (arm, series) in enumerate(arms.items()):
        for row, name in enumerate(names):
            ax = axes[row, column]
            _shade(ax, series)
            _mark(ax, series, events.get(arm), name)
            instants = _instants(series, events.get(arm), name)
            _plot(ax, series.time_s, CM * series.leader_output_m, instants, color="black", ls="--", lw=1.0)
            _plot(ax, series.time_s, CM * series.output_m[:, row], instants,
                  color=AGENT_COLORS[row % len(AGENT_COLORS)], lw=0.9)
            if column == 0:
                ax.set_ylabel(f"{name}\n$y$ [cm]")
    handles = [_line("black", r"leader $y_0$", ls="--")] + [
        _line(AGENT_COLORS[k % len(AGENT_COLORS)], f"{name} output $y$") for k, name in enumerate(names)
    ]
    return _finish(plt, figure, axes, arms, handles, path, events)


def reference_figure(plt, arms: dict, agent: str, path: Path, title: str, number: str, events: dict | None = None) -> Path:
    """Figs. 2.5-2.7: one agent against its reference model, and the error y - y_r."""
    first = next(iter(arms.values()))
    k = first.agents.index(agent)
    color = AGENT_COLORS[k % len(AGENT_COLORS)]
    figure, axes = _grid(plt, 2, len(arms), f"{title}: {agent} and its reference model (cf. thesis Fig. {number})", 2.2)
    events = events or {}
    for column, (arm, series) in enumerate(arms.items()):
        top, bottom = axes[0, column], axes[1, column]
        for ax in (top, bottom):
            _shade(ax, series)
            _mark(ax, series, events.get(arm), agent)
        instants = _instants(series, events.get(arm), agent)
        _plot(top, series.time_s, CM * series.reference_output_m[:, k], instants, color="#ff7f0e", ls="--", lw=1.0)
        _plot(top, series.time_s, CM * series.output_m[:, k], instants, color=color, lw=0.9)
        _plot(bottom, series.time_s, CM * (series.output_m[:, k] - series.reference_output_m[:, k]), instants,
              color=color, lw=0.8)
        bottom.axhline(0.0, color="black", lw=0.6)
    axes[0, 0].set_ylabel(r"$y$, $y_r$ [cm]")
    axes[1, 0].set_ylabel(r"$\tilde y = y - y_r$ [cm]")
    handles = [_line("#ff7f0e", r"reference model $y_r$", ls="--"), _line(color, f"{agent} output $y$")]
    return _finish(plt, figure, axes, arms, handles, path, events)


def angles_figure(plt, arms: dict, path: Path, title: str, events: dict | None = None) -> Path | None:
    """Fig. 2.8: the pendulum angles (agents with a pendulum only)."""
    first = next(iter(arms.values()))
    rows = [k for k in range(len(first.agents)) if not np.all(np.isnan(first.angle_rad[:, k]))]
    if not rows:
        return None
    figure, axes = _grid(plt, len(rows), len(arms), f"{title}: pendulum angles (cf. thesis Fig. 2.8)")
    events = events or {}
    for column, (arm, series) in enumerate(arms.items()):
        for row, k in enumerate(rows):
            ax = axes[row, column]
            _shade(ax, series)
            _mark(ax, series, events.get(arm), first.agents[k])
            ax.axhline(0.0, color="black", lw=0.6)
            _plot(ax, series.time_s, DEG * series.angle_rad[:, k], _instants(series, events.get(arm), first.agents[k]),
                  color=AGENT_COLORS[k % len(AGENT_COLORS)], lw=0.8)
            if column == 0:
                ax.set_ylabel(f"{first.agents[k]}\n$\\theta$ [deg]")
    handles = [_line(AGENT_COLORS[k % len(AGENT_COLORS)], f"{first.agents[k]} angle $\\theta$") for k in rows]
    return _finish(plt, figure, axes, arms, handles, path, events)


def voltages_figure(plt, arms: dict, path: Path, title: str, limit_v: float | None, events: dict | None = None) -> Path:
    """Fig. 2.9: the motor voltages."""
    first = next(iter(arms.values()))
    names = first.agents
    figure, axes = _grid(plt, len(names), len(arms), f"{title}: control inputs (cf. thesis Fig. 2.9)")
    events = events or {}
    for column, (arm, series) in enumerate(arms.items()):
        for row, name in enumerate(names):
            ax = axes[row, column]
            _shade(ax, series)
            _mark(ax, series, events.get(arm), name)
            if limit_v:
                for sign in (-1, 1):
                    ax.axhline(sign * limit_v, color="black", ls=":", lw=0.8)
            _plot(ax, series.time_s, series.voltage_v[:, row], _instants(series, events.get(arm), name),
                  color=AGENT_COLORS[row % len(AGENT_COLORS)], lw=0.6)
            if column == 0:
                ax.set_ylabel(f"{name}\n$u$ [V]")
    handles = [_line(AGENT_COLORS[k % len(AGENT_COLORS)], f"{name} voltage $u$") for k, name in enumerate(names)]
    if limit_v:
        handles.append(_line("black", f"$\\pm${limit_v:g} V limit", ls=":"))
    return _finish(plt, figure, axes, arms, handles, path, events)


def weight_norms_figure(plt, arms: dict, path: Path, title: str, w_max: dict, events: dict | None = None) -> Path:
    """Fig. 2.10: ||What_i|| with the projection bound W_max."""
    first = next(iter(arms.values()))
    names = first.agents
    figure, axes = _grid(plt, len(names), len(arms), f"{title}: norm of the estimated weights (cf. thesis Fig. 2.10)")
    events = events or {}
    for column, (arm, series) in enumerate(arms.items()):
        for row, name in enumerate(names):
            ax = axes[row, column]
            _shade(ax, series)
            _mark(ax, series, events.get(arm), name)
            bound = w_max.get(name)
            if bound is not None and math.isfinite(bound):
                ax.axhline(bound, color="#d62728", ls="--", lw=1.0)
            _plot(ax, series.time_s, series.weight_norm[:, row], _instants(series, events.get(arm), name),
                  color=AGENT_COLORS[row % len(AGENT_COLORS)], lw=0.9)
            ax.set_ylim(bottom=-0.05 * max(bound or 1.0, 1e-3), top=1.15 * max(bound or 0.0, float(np.nanmax(series.weight_norm[:, row], initial=0.0)), 1e-3))
            if column == 0:
                ax.set_ylabel(f"{name}\n" + r"$\|\hat W\|$")
    handles = [_line(AGENT_COLORS[k % len(AGENT_COLORS)], f"{name} " + r"$\|\hat W\|$") for k, name in enumerate(names)]
    handles.append(_line("#d62728", r"$W_{max}$", ls="--"))
    return _finish(plt, figure, axes, arms, handles, path, events)


def write_figures(
    arms: dict[str, TimeSeries],
    out_dir,
    *,
    title: str,
    w_max: dict | float | None = None,
    voltage_limit_v: float | None = 10.0,
    events: dict[str, list[dict]] | None = None,
    jobs: int = 1,
) -> list[Path]:
    """Write the Figs. 2.4-2.10 set into ``out_dir``; one column per arm. Returns the files.

    ``events``: per arm, the run's events as in metrics.json (fault windows are shaded and
    monitor events marked; see the module docstring). ``jobs``: :func:`draw_figures`."""
    tasks = figure_tasks(arms, out_dir, title=title, w_max=w_max, voltage_limit_v=voltage_limit_v, events=events)
    return draw_figures(tasks, jobs)


def figure_tasks(arms: dict[str, TimeSeries], out_dir, *, title: str, w_max: dict | float | None = None,
                 voltage_limit_v: float | None = 10.0,
                 events: dict[str, list[dict]] | None = None) -> list[tuple[Path, object]]:
    """The figures of :func:`write_figures` (:func:`figure_stems`) as (path, draw) pairs, ``draw()`` writing one."""
    out = Path(out_dir)
    first = next(iter(arms.values()))
    if not isinstance(w_max, dict):
        w_max = {name: w_max for name in first.agents} if w_max is not None else {}
    plt = _Pyplot()
    draw = {
        "tracking": lambda path: tracking_figure(plt(), arms, path, title, events),
        "angles": lambda path: angles_figure(plt(), arms, path, title, events),
        "voltages": lambda path: voltages_figure(plt(), arms, path, title, voltage_limit_v, events),
        "weight_norms": lambda path: weight_norms_figure(plt(), arms, path, title, w_max, events),
        "law_fields": lambda path: law_fields_figure(plt(), arms, path, title, events),
    }
    for k, name in enumerate(first.agents):
        number = f"2.{5 + k}" if k < 3 else "2.5-2.7"
        draw[f"reference_{name}"] = partial(lambda agent, number, path: reference_figure(
            plt(), arms, agent, path, title, number, events), name, number)
    return [(out / f"{stem}.png", partial(draw[stem], out / f"{stem}.png")) for stem in figure_stems(arms)]


class _Pyplot:
    """matplotlib.pyplot, configured (:func:`_pyplot`) on first use."""

    def __init__(self):
        self._plt = None

    def __call__(self):
        if self._plt is None:
            self._plt = _pyplot()
        return self._plt


def draw_figures(tasks: list[tuple[Path, object]], jobs: int = 1) -> list[Path]:
    """Run figure ``tasks`` ((path, draw) pairs, e.g. :func:`figure_tasks`, of any number of
    figure sets) in ``jobs`` processes at once: this one and ``jobs - 1`` forked from it (which
    inherit the series and the imported matplotlib: nothing is sent to them), where this
    process can fork safely (no other thread runs), else all here. Returns the files written,
    in the tasks' order; a helper that fails is a RuntimeError naming its figures."""
    jobs = max(1, min(int(jobs), len(tasks)))
    if jobs == 1 or not _can_fork():
        return [path for path, draw in tasks if draw() is not None]
    import os

    groups = [tasks[k::jobs] for k in range(jobs)]
    children = {}
    for group in groups[1:]:
        pid = os.fork()
        if pid == 0:  # the child: draw, then leave at once (no atexit handlers, no flushing of the parent's buffers)
            code = 1
            try:
                for _, draw in group:
                    draw()
                code = 0
            except BaseException as error:  # noqa: BLE001 - reported by the parent through the exit code
                names = ", ".join(path.name for path, _ in group)
                os.write(2, f"mjbench: drawing {names} failed: {type(error).__name__}: {error}\n".encode())
            finally:
                os._exit(code)
        children[pid] = group
    try:
        for _, draw in groups[0]:
            draw()
    finally:
        failed = []
        for pid, group in children.items():
            _, status = os.waitpid(pid, 0)
            if not (os.WIFEXITED(status) and os.WEXITSTATUS(status) == 0):
                failed += [str(path) for path, _ in group]
    if failed:
        raise RuntimeError(f"drawing {', '.join(failed)} failed in a helper process (see above)")
    return [path for path, _ in tasks if path.is_file()]


def figure_stems(arms: dict[str, TimeSeries]) -> list[str]:
    """The figures :func:`write_figures` draws for ``arms``, in order (file stems): tracking,
    reference_NAME per agent, angles (some pendulum), voltages, weight_norms (a law with
    adaptive weights), law_fields (a law other than the thesis' declaring scalar fields)."""
    first = next(iter(arms.values()))
    stems = ["tracking"] + [f"reference_{name}" for name in first.agents]
    if not np.isnan(first.angle_rad).all():  # angles_figure's rows: the first arm's agents with a pendulum
        stems.append("angles")
    stems.append("voltages")
    if any(not np.isnan(series.weight_norm).all() for series in arms.values()):
        stems.append("weight_norms")
    if _law_field_rows(arms):
        stems.append("law_fields")
    return stems


def _can_fork() -> bool:
    import os
    import threading

    return hasattr(os, "fork") and threading.active_count() == 1 and _ON_FIGURE is None


MAX_FIELD_ROWS = 12


def law_fields_figure(plt, arms: dict, path: Path, title: str, events: dict | None = None) -> Path | None:
    """The scalar fields declared by laws other than the thesis' (one row per agent and field,
    one column per arm), or None when there are none."""
    rows = _law_field_rows(arms)
    if not rows:
        return None
    figure, axes = _grid(plt, len(rows), len(arms), f"{title}: the law's logged fields")
    events = events or {}
    for column, (arm, series) in enumerate(arms.items()):
        for row, key in enumerate(rows):
            ax = axes[row, column]
            agent, name = key.split("/", 1)
            _shade(ax, series)
            _mark(ax, series, events.get(arm), agent)
            values = series.fields.get(key)
            if values is not None:
                k = series.agents.index(agent) if agent in series.agents else 0
                _plot(ax, series.time_s, values, _instants(series, events.get(arm), agent),
                      color=AGENT_COLORS[k % len(AGENT_COLORS)], lw=0.9)
            if column == 0:
                unit = series.field_units.get(key, "")
                ax.set_ylabel(f"{agent}\n{name}" + (f" [{unit}]" if unit else ""), fontsize=8)
    return _finish(plt, figure, axes, arms, [], path, events)


def _law_field_rows(arms: dict) -> list[str]:
    """The rows of :func:`law_fields_figure`: each scalar field (``agent/field``) with a finite
    sample, of the laws other than the thesis', at most MAX_FIELD_ROWS."""
    rows = []
    for series in arms.values():
        if series.law == "thesis":
            continue
        for key, values in series.fields.items():
            if values.ndim == 1 and key not in rows and np.isfinite(values).any():
                rows.append(key)
    return rows[:MAX_FIELD_ROWS]


RMS_PANELS = (
    ("rms_tracking_error_m", r"RMS($y - y_0$) [cm]", CM),
    ("rms_reference_error_m", r"RMS($y - y_r$) [cm]", CM),
    ("rms_pendulum_angle_rad", r"RMS($\theta$) [deg]", DEG),
)


def write_rms_bars(metrics_by_arm: dict, path, *, title: str) -> Path:
    """A per-agent bar chart of the RMS values, one bar per arm (off grey, on green)."""
    plt = _pyplot()
    arms = list(metrics_by_arm)
    names = list(metrics_by_arm[arms[0]]["agents"])
    colors = {arm: (OFF_COLOR if "off" in arm else ON_COLOR) for arm in arms}
    if len(set(colors.values())) < len(arms):
        colors = {arm: AGENT_COLORS[k % len(AGENT_COLORS)] for k, arm in enumerate(arms)}
    t0, t1 = metrics_by_arm[arms[0]]["window_s"]
    width, height = 10.0, 3.5
    figure, axes = plt.subplots(1, len(RMS_PANELS), figsize=(width, height), dpi=DPI)
    left, right, gap = 0.55, 0.1, 0.75  # inches: y label and tick labels left of each panel
    panel = (width - left - right - (len(RMS_PANELS) - 1) * gap) / len(RMS_PANELS)
    figure.subplots_adjust(left=left / width, right=1.0 - right / width, wspace=gap / panel,
                           bottom=(0.3 + LEGEND_ROW_IN + LEGEND_PAD_IN) / height, top=1.0 - 0.45 / height)
    what = "adaptation off vs on" if arms == ["adaptive_off", "adaptive_on"] else " vs ".join(arms)
    figure.suptitle(f"{title}: RMS over t = {t0:g} .. {t1:g} s, {what}", fontsize=10, y=1.0 - 0.08 / height, va="top")
    width = 0.8 / len(arms)
    x = np.arange(len(names))
    for ax, (key, label, scale) in zip(axes, RMS_PANELS):
        for k, arm in enumerate(arms):
            values = [metrics_by_arm[arm]["agents"][name][key] for name in names]
            heights = [scale * v if v is not None else 0.0 for v in values]
            bars = ax.bar(x + (k - (len(arms) - 1) / 2) * width, heights, width, color=colors[arm], label=ARM_TITLES.get(arm, arm))
            for bar, value in zip(bars, values):
                text = "n/a" if value is None else f"{scale * value:.3g}"
                ax.annotate(text, (bar.get_x() + bar.get_width() / 2, bar.get_height()), ha="center", va="bottom", fontsize=7,
                            xytext=(0, 1), textcoords="offset points")
        ax.set_xticks(x, names)
        ax.set_ylabel(label)
        ax.grid(axis="x", visible=False)
        ax.margins(y=0.15)
    handles, labels = axes[0].get_legend_handles_labels()
    figure.legend(handles, labels, loc="lower center", bbox_to_anchor=(0.5, LEGEND_PAD_IN / height), ncol=len(arms),
                  frameon=False, borderaxespad=0.0, borderpad=0.0)
    return _save(plt, figure, Path(path))


__all__ = ["write_figures", "write_rms_bars", "ARM_TITLES"]
