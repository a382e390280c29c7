"""Results on disk and on the terminal: metrics tables, design reports, run folders."""

from __future__ import annotations

import json
import math
from pathlib import Path

import yaml

from mjbench import __version__
from mjbench.io.atomic import write_text_atomic
from mjbench.sim.metrics import law_summary


def _json(obj) -> str:
    return json.dumps(obj, indent=2, allow_nan=False) + "\n"


def scenario_yaml(scenario) -> str:
    """The scenario as run, as YAML (every default made explicit)."""
    return yaml.safe_dump(scenario.model_dump(mode="json"), sort_keys=False)


def write_run(out: Path, result, *, figures: bool = True, figure_jobs: int = 1) -> list[Path]:
    """DIR/metrics.json, design.json, timeseries.npz, scenario.yaml (each written atomically),
    and DIR/figures/*.png (thesis Figs. 2.4-2.10, :mod:`mjbench.io.figures`, drawn in
    ``figure_jobs`` processes). Returns the figures."""
    import mujoco

    out.mkdir(parents=True, exist_ok=True)
    temporary = out / ".timeseries.npz.tmp.npz"
    result.series.save(temporary)
    temporary.replace(out / "timeseries.npz")
    write_text_atomic(out / "scenario.yaml", scenario_yaml(result.scenario))
    write_text_atomic(out / "design.json", _json(result.design))
    run_info = {
        "scenario": result.scenario.name,
        "seed": result.scenario.seed,
        "adaptation": result.scenario.adaptation.model_dump(mode="json"),
        "steps": result.steps,
        "controller_implementation": result.implementation,
        "law": getattr(result, "law", "thesis"),
        "law_settings": getattr(result, "law_settings", {}),
        "wall_time_s": result.wall_time_s,
        "mujoco_version": mujoco.__version__,
        "mjbench_version": __version__,
    }
    write_text_atomic(out / "run.json", _json(run_info))
    write_text_atomic(out / "metrics.json", _json(metrics_with_fields(result.metrics, result.series)))
    if not figures:
        return []
    return write_run_figures(out / "figures", {"run": result.series}, result.scenario,
                             events={"run": figure_events(result.metrics)}, jobs=figure_jobs)


def figure_events(metrics: dict) -> list[dict]:
    """A run's events (metrics.json) for its figures, with one ``safety_filter_episode``
    ({time_s, end_s, agent, detail}) per episode of the safety filter's action
    (``metrics["safety_filter"]["episodes"]``), which the figures shade."""
    episodes = (metrics.get("safety_filter") or {}).get("episodes") or []
    return list(metrics.get("events", [])) + [
        {"kind": "safety_filter_episode", "time_s": e["start_s"], "end_s": e["end_s"], "agent": e["agent"],
         "detail": e["constraint"]} for e in episodes]


def logged_filter_episodes(agent_signals: dict, gap_s: float = 0.1) -> list[dict]:
    """The safety filter's episodes as a run log shows them (``safety_filter_episode`` entries
    for the figures, :func:`figure_events`' form): per agent, the record instants where
    ``u_filtered_v`` differs from ``u_commanded_v``, runs of them less than ``gap_s`` (s) apart
    merged. At the record rate, so an episode shorter than a record period between two records is
    not seen; a log without ``u_filtered_v`` (no filter) gives none."""
    import numpy as np

    out = []
    for name, signals in agent_signals.items():
        if "u_filtered_v" not in signals:
            continue
        t = np.asarray(signals["time_s"], dtype=float)
        acted = t[np.asarray(signals["u_filtered_v"]) != np.asarray(signals["u_commanded_v"])]
        if not acted.size:
            continue
        period = float(t[1] - t[0]) if t.size > 1 else 0.0
        start = last = float(acted[0])
        for value in acted[1:].tolist():
            if value - last > gap_s + 1e-9:
                out.append({"kind": "safety_filter_episode", "time_s": start, "end_s": last + period, "agent": name,
                            "detail": "from the log"})
                start = value
            last = value
        out.append({"kind": "safety_filter_episode", "time_s": start, "end_s": last + period, "agent": name,
                    "detail": "from the log"})
    return sorted(out, key=lambda e: (e["time_s"], e["agent"]))


def metrics_with_fields(metrics: dict, series) -> dict:
    """The metrics object with the law's declared fields summarized (``law.fields``) when the
    series recorded them (:func:`mjbench.sim.metrics.law_summary`)."""
    if not getattr(series, "fields", None):
        return metrics
    return {**metrics, "law": law_summary(series, tuple(metrics["window_s"]))}


def run_figure_tasks(folder: Path, arms: dict, scenario, events: dict | None = None) -> list:
    """The Figs. 2.4-2.10 set for ``arms`` ({arm: TimeSeries}) of one scenario, as the (path, draw)
    tasks of :func:`mjbench.io.figures.figure_tasks` (its title, W_max and voltage limit from the
    scenario); ``events`` ({arm: metrics.json events}) shades the fault windows and marks the
    monitor's events."""
    from mjbench.io.figures import figure_tasks

    return figure_tasks(arms, folder, title=scenario.name, w_max=scenario.controller.w_max,
                        voltage_limit_v=scenario.platform.motor.voltage_limit_v, events=events)


def write_run_figures(folder: Path, arms: dict, scenario, events: dict | None = None, *,
                      jobs: int = 1) -> list[Path]:
    """Draw :func:`run_figure_tasks` in ``jobs`` processes (:func:`mjbench.io.figures.draw_figures`)."""
    from mjbench.io.figures import draw_figures

    return draw_figures(run_figure_tasks(folder, arms, scenario, events), jobs)


def comparison_figure_tasks(out: Path, results: dict) -> list:
    """A comparison's own figures as tasks: OUT/figures with the arms side by side, then
    rms_bars.png (RMS off vs on per agent)."""
    from mjbench.io.figures import write_rms_bars

    scenario = next(iter(results.values())).scenario
    tasks = run_figure_tasks(out / "figures", {arm: r.series for arm, r in results.items()}, scenario,
                             events={arm: figure_events(r.metrics) for arm, r in results.items()})
    bars = out / "figures" / "rms_bars.png"
    tasks.append((bars, lambda: write_rms_bars({arm: r.metrics for arm, r in results.items()}, bars,
                                               title=scenario.name)))
    return tasks


def write_comparison(out: Path, results: dict, *, figures: bool = True, arms_written: bool = False) -> list[Path]:
    """DIR/comparison.json as {"arms": {arm: metrics}} plus one run folder per arm (unless
    ``arms_written``: the arms' processes wrote them); DIR/figures/ with both arms side by side
    and rms_bars.png (RMS off vs on per agent). Returns the figures."""
    out.mkdir(parents=True, exist_ok=True)
    files = []
    for arm, result in results.items():
        if not arms_written:
            files += write_run(out / arm, result, figures=figures)
    write_text_atomic(out / "comparison.json", _json({"arms": {arm: metrics_with_fields(r.metrics, r.series)
                                                               for arm, r in results.items()}}))
    if figures:
        from mjbench.io.figures import draw_figures

        files += draw_figures(comparison_figure_tasks(out, results))
    return files


METRIC_COLUMNS = (
    ("rms_tracking_error_m", "RMS y-y0 [cm]", 100.0),
    ("rms_reference_error_m", "RMS y-yr [cm]", 100.0),
    ("rms_pendulum_angle_rad", "RMS theta [deg]", 180.0 / math.pi),
    ("max_abs_voltage_v", "max|u| [V]", 1.0),
    ("max_weight_norm", "max|W|", 1.0),
)


def format_metrics_table(metrics_by_arm: dict) -> str:
    """A per-agent table, one row per (agent, arm); with two arms, the on/off ratio of the RMS values."""
    arms = list(metrics_by_arm)
    first = metrics_by_arm[arms[0]]
    t0, t1 = first["window_s"]
    width = max([13] + [len(a) + 1 for a in arms] + [len(f"{a}/{arms[0]}") + 1 for a in arms[1:]] if len(arms) > 2 else [13])
    header = f"{'agent':<8} {'arm':<{width}}" + "".join(f"{title:>17}" for _, title, _ in METRIC_COLUMNS)
    lines = [f"metrics over t = {t0:g} .. {t1:g} s", header, "-" * len(header)]
    for agent in first["agents"]:
        for arm in arms:
            values = metrics_by_arm[arm]["agents"][agent]
            cells = "".join(
                f"{'-':>17}" if values[key] is None else f"{values[key] * scale:>17.4f}" for key, _, scale in METRIC_COLUMNS
            )
            lines.append(f"{agent:<8} {arm:<{width}}{cells}")
        off = metrics_by_arm[arms[0]]["agents"][agent]
        for arm in arms[1:]:  # each arm's RMS relative to the first arm's
            on = metrics_by_arm[arm]["agents"][agent]
            cells = ""
            for key, _, _ in METRIC_COLUMNS[:3]:
                ratio = on[key] / off[key] if off[key] not in (None, 0.0) and on[key] is not None else None
                cells += f"{'-':>17}" if ratio is None else f"{ratio:>17.3f}"
            label = "on/off" if len(arms) == 2 else f"{arm}/{arms[0]}"
            lines.append(f"{agent:<8} {label:<{width}}{cells}")
    return "\n".join(lines)


def _number(value, spec: str) -> str:
    return format(value, spec) if isinstance(value, (int, float)) else str(value)


def format_design_report(report: dict) -> str:
    """The design checks, one line per agent and one for the network."""
    lines = ["design checks (thesis Sec. 2.4): A_fi Hurwitz, gamma_i (eq. 2.14), rho(FA), (2.15), Assumptions 4-7"]
    graph = report["graph"]
    edges = ", ".join(f"{j}->{i}" for j, i, _ in graph["edges"]) or "none"
    lines.append(f"  graph: leader -> {', '.join(graph['leader_connected'])}; edges {edges}; rho(FA) = {report['rho_FA']:.4f}")
    for agent in report["agents"]:
        slowest = max(agent["A_f_eigenvalues"], key=lambda e: e[0])
        lines.append(
            f"  {agent['name']}: A_f Hurwitz {agent['A_f_hurwitz']} (slowest {slowest[0]:.4f}{slowest[1]:+.4f}j), "
            f"gamma = {_number(agent['gamma'], '.6f')}, "
            f"gamma*rho(FA) = {_number(report['condition_2_15'][agent['name']], '.4f')}, "
            f"A5 {agent['assumption5']}, A6 {agent['assumption6']}, A7 {agent['assumption7']}"
        )
    slowest = report["coupled_slowest_eigenvalue"]
    lines.append(
        f"  network: Assumption 4 {report['assumption4']}, coupled reference models Hurwitz {report['coupled_hurwitz']} "
        f"(slowest mode {slowest[0]:.4f} 1/s)"
    )
    violations = report["violations"]
    lines.append("  result: " + ("all checks pass" if not violations else "VIOLATED: " + "; ".join(violations)))
    return "\n".join(lines)
