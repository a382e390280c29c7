"""The leaderboard of a suite: per law, its metrics per scenario and a summary against the baseline.

For every run r (a scenario and a seed) of a law and the baseline's run with the same scenario
and seed (default: Table 2.1 without adaptation, ``adaptive_off``):

* ``rms_tracking_error_ratio``   mean over agents of RMS(y_i - y0) / baseline's (law-independent)
* ``rms_reference_error_ratio``  mean over agents of RMS(y_i - y_ri) / baseline's, y_ri the
                                 reference the law reports (Table 2.1: its reference model's output;
                                 consensus: the neighbour average; centralized LQR: y0)
* ``rms_pendulum_angle_ratio``   mean over pendulum agents of RMS(theta_i) / baseline's
* ``control_energy_v2_s``        sum over agents of int u_i^2 dt over the analysis window
* ``saturated_fraction``         mean over agents of the fraction of samples at the DAC limit
* ``monitor_failures``           pendulum-limit and end-stop events of the run (count), plus 1
                                 if the run did not complete (stopped, diverged, failed)

each as ``{"n", "mean", "std", "ci95"}`` over the runs (a Student-t 95 % interval; scenarios
whose runs do not depend on the seed count once). A run that failed contributes only to
``monitor_failures``.
"""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path

from mjbench.io.atomic import write_text_atomic
from mjbench.sweep.summary import interval

SUMMARY_KEYS = ("rms_tracking_error_ratio", "rms_reference_error_ratio", "rms_pendulum_angle_ratio",
                "control_energy_v2_s", "saturated_fraction", "monitor_failures")
FAILURE_EVENTS = ("pendulum_limit", "stop_contact")
TITLES = {
    "rms_tracking_error_ratio": "RMS(y-y0) / base",
    "rms_reference_error_ratio": "RMS(y-yr) / base",
    "rms_pendulum_angle_ratio": "RMS theta / base",
    "control_energy_v2_s": "energy [V^2 s]",
    "saturated_fraction": "saturated",
    "monitor_failures": "failures",
}


def _mean(values) -> float | None:
    values = [v for v in values if v is not None and math.isfinite(v)]
    return sum(values) / len(values) if values else None


def _ratios(law_agents: dict, base_agents: dict, key: str) -> float | None:
    ratios = []
    for agent, values in law_agents.items():
        a, b = values.get(key), base_agents.get(agent, {}).get(key)
        if a is not None and b not in (None, 0.0):
            ratios.append(a / b)
    return _mean(ratios)


def run_summary(record: dict, base: dict | None) -> dict:
    """The summary values of one run against its baseline run (module docstring)."""
    events = record.get("events") or {}
    failures = sum(int(events.get(kind, 0)) for kind in FAILURE_EVENTS) + (0 if record.get("status") == "ok" else 1)
    out = {key: None for key in SUMMARY_KEYS}
    out["monitor_failures"] = float(failures)
    metrics = record.get("metrics") if record.get("status") in ("ok", "stopped") else None
    if not metrics:
        return out
    agents = metrics["agents"]
    base_agents = (base or {}).get("metrics", {}).get("agents", {}) if base and base.get("metrics") else {}
    for key, metric in (("rms_tracking_error_ratio", "rms_tracking_error_m"),
                        ("rms_reference_error_ratio", "rms_reference_error_m"),
                        ("rms_pendulum_angle_ratio", "rms_pendulum_angle_rad")):
        out[key] = _ratios(agents, base_agents, metric) if base_agents else None
    energies = [v.get("control_energy_v2_s") for v in agents.values()]
    out["control_energy_v2_s"] = sum(energies) if all(e is not None for e in energies) else None
    out["saturated_fraction"] = _mean([v.get("saturated_fraction") for v in agents.values()])
    return out


def build_leaderboard(plan, records: dict, information: dict | None = None) -> dict:
    """``{"suite", "baseline", "laws": {LAW: {"law", "information", "settings", "scenarios":
    {SCENARIO: M}, "summary": {KEY: interval}}}}``; M is the metrics object averaged over seeds
    (``agents``, ``window_s``) with ``seeds`` (each seed's agents) and ``status``.
    ``information``: label -> "local" / "global" for rows that are not registered laws (a
    learning-environment policy, :mod:`mjbench.suite.policies`)."""
    from mjbench.laws.registry import get_law

    baseline = plan.suite.baseline
    by_key = {(r.scenario_name, r.arm, r.seed): records.get(r.run_id) for r in plan.runs}
    laws = {}
    information = information or {}
    for arm in plan.arms:
        cls = None if arm.label in information else get_law(arm.law)
        scenarios, values = {}, {key: [] for key in SUMMARY_KEYS}
        for entry in plan.suite.scenarios:
            runs = [r for r in plan.runs if r.scenario_name == entry.name and r.arm == arm.label]
            seeds, statuses = {}, {}
            for run in runs:
                record = by_key.get((entry.name, arm.label, run.seed))
                if record is None:
                    continue
                statuses[str(run.seed)] = record.get("status")
                if record.get("metrics"):
                    seeds[str(run.seed)] = record["metrics"]
                summary = run_summary(record, by_key.get((entry.name, baseline, run.seed)))
                for key in SUMMARY_KEYS:
                    values[key].append(summary[key])
            scenarios[entry.name] = _averaged(seeds, statuses)
        laws[arm.label] = {
            "law": arm.law,
            "settings": arm.settings,
            "adaptation": arm.adaptation,
            "information": information.get(arm.label) or getattr(cls, "information", "local"),
            "scenarios": scenarios,
            "summary": {key: interval(vals) for key, vals in values.items()},
        }
    return {"suite": plan.name, "baseline": baseline, "seeds": list(plan.suite.seeds),
            "seeded_scenarios": plan.seeded, "laws": laws}


def _averaged(seeds: dict, statuses: dict) -> dict:
    if not seeds:
        return {"window_s": None, "agents": {}, "seeds": {}, "status": statuses}
    first = next(iter(seeds.values()))
    agents = {}
    for agent, values in first["agents"].items():
        agents[agent] = {key: _mean([m["agents"][agent].get(key) for m in seeds.values()]) for key in values}
    return {"window_s": first["window_s"], "agents": agents,
            "seeds": {seed: m["agents"] for seed, m in seeds.items()}, "status": statuses}


def _cell(summary: dict, key: str, scale: float = 1.0, digits: int = 3) -> str:
    item = summary[key]
    if item["mean"] is None:
        return "-"
    text = f"{item['mean'] * scale:.{digits}f}"
    if item["ci95"] is not None:
        low, high = item["ci95"]
        text += f" [{low * scale:.{digits}f}, {high * scale:.{digits}f}]"
    return text


def ranked(board: dict) -> list[str]:
    """Law labels ordered by mean tracking-error ratio (best first; laws without it last)."""
    def key(label):
        mean = board["laws"][label]["summary"]["rms_tracking_error_ratio"]["mean"]
        return (mean is None, mean if mean is not None else 0.0)
    return sorted(board["laws"], key=key)


def leaderboard_markdown(board: dict) -> str:
    """The summary as a Markdown table, best tracking first; centralized laws are marked."""
    head = ["law"] + [TITLES[k] for k in SUMMARY_KEYS] + ["runs"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for label in ranked(board):
        entry = board["laws"][label]
        tag = " (centralized)" if entry["information"] == "global" else ""
        s = entry["summary"]
        cells = [f"{label}{tag}"] + [_cell(s, k, digits=2 if k in ("control_energy_v2_s", "monitor_failures") else 3)
                                     for k in SUMMARY_KEYS] + [str(s["monitor_failures"]["n"])]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def leaderboard_csv(board: dict) -> str:
    columns = ["law", "law_name", "information"] + [f"{k}_{part}" for k in SUMMARY_KEYS for part in ("mean", "low", "high", "n")]
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(columns)
    for label in ranked(board):
        entry = board["laws"][label]
        row = [label, entry["law"], entry["information"]]
        for key in SUMMARY_KEYS:
            item = entry["summary"][key]
            low, high = item["ci95"] if item["ci95"] is not None else (None, None)
            row += ["" if v is None else repr(v) for v in (item["mean"], low, high)] + [str(item["n"])]
        writer.writerow(row)
    return buffer.getvalue()


def plot_leaderboard(board: dict, path: Path) -> Path:
    """Two panels: the tracking-error ratio per law with its 95 % interval, and the
    law x scenario map of the mean reference-error ratio against the baseline."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    order = ranked(board)
    baseline = board["baseline"]
    scenarios = list(next(iter(board["laws"].values()))["scenarios"])
    fig, (left, right) = plt.subplots(1, 2, figsize=(13, 0.45 * len(order) + 2.2), gridspec_kw={"width_ratios": [1, 1.6]})
    means, lows, highs = [], [], []
    for label in order:
        item = board["laws"][label]["summary"]["rms_tracking_error_ratio"]
        m = item["mean"] if item["mean"] is not None else np.nan
        low, high = item["ci95"] if item["ci95"] is not None else (m, m)
        means.append(m)
        lows.append(m - low)
        highs.append(high - m)
    y = np.arange(len(order))
    colors = ["#c44e52" if board["laws"][l]["information"] == "global" else "#4c72b0" for l in order]
    left.barh(y, means, xerr=[lows, highs], color=colors, capsize=3)
    left.axvline(1.0, color="k", lw=0.8, ls="--")
    left.set_yticks(y, [f"{l} (centralized)" if board["laws"][l]["information"] == "global" else l for l in order])
    left.invert_yaxis()
    left.set_xlabel(f"RMS(y - y0) / {baseline} (mean over agents and runs, 95 % CI)")
    grid = np.full((len(order), len(scenarios)), np.nan)
    base_scen = board["laws"][baseline]["scenarios"]
    for i, label in enumerate(order):
        for j, name in enumerate(scenarios):
            law_agents = board["laws"][label]["scenarios"][name]["agents"]
            base_agents = base_scen[name]["agents"]
            r = _ratios(law_agents, base_agents, "rms_tracking_error_m") if law_agents and base_agents else None
            grid[i, j] = np.nan if r is None else r
    image = right.imshow(np.log2(grid), cmap="RdBu_r", vmin=-1.5, vmax=1.5, aspect="auto")
    for i in range(len(order)):
        for j in range(len(scenarios)):
            if np.isfinite(grid[i, j]):
                right.text(j, i, f"{grid[i, j]:.2f}", ha="center", va="center", fontsize=7)
    right.set_xticks(range(len(scenarios)), scenarios, rotation=35, ha="right", fontsize=8)
    right.set_yticks(range(len(order)), order, fontsize=8)
    fig.colorbar(image, ax=right, label=f"log2 RMS(y - y0) / {baseline}")
    right.set_title("per scenario (mean over seeds)", fontsize=9)
    fig.suptitle(f"suite {board['suite']}: leaderboard", fontsize=11)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_name(f".{path.stem}.tmp.png")
    fig.savefig(temporary, dpi=110)
    plt.close(fig)
    temporary.replace(path)
    return path


def write_leaderboard(out: Path, plan, records: dict, information: dict | None = None) -> list[Path]:
    """DIR/leaderboard.json, leaderboard.csv, leaderboard.md and leaderboard.png."""
    board = build_leaderboard(plan, records, information)
    out = Path(out)
    files = [out / "leaderboard.json", out / "leaderboard.csv", out / "leaderboard.md"]
    write_text_atomic(files[0], json.dumps(board, indent=1, allow_nan=False, default=str) + "\n")
    write_text_atomic(files[1], leaderboard_csv(board))
    write_text_atomic(files[2], f"# suite {plan.name}: leaderboard (ratios against {board['baseline']})\n\n"
                      + leaderboard_markdown(board))
    files.append(plot_leaderboard(board, out / "leaderboard.png"))
    return files
