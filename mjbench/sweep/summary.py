"""A sweep's summary: mean and 95 % t-interval per point (and per axis value), arm and agent.

Only runs with status ``ok`` enter the statistics; the counts of the others are reported per
point. With both arms, ``ratio_on_off`` is RMS(adaptive_on) / RMS(adaptive_off), paired by
repetition (the two arms of one repetition share their seed), so below 1 means adaptation
helped. The interval is the Student-t one, mean +/- t_{0.975, n-1} s / sqrt(n); it is null for
n < 2. ``claims: thesis`` adds, per point, the thesis' Sec. 2.6 claims: agents 1 and 3 improve
(ratio of RMS(y - y_r) below 1), agent 3 the most, agent 2 unchanged (ratio within 5 % of 1),
and the estimated weights of agents 1 and 3 reach W_max (max ||What|| >= 0.99 W_max).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from mjbench.io.atomic import write_text_atomic

RATIO_METRICS = ("rms_reference_error_m", "rms_tracking_error_m", "rms_pendulum_angle_rad")
PLOT_METRIC = "rms_reference_error_m"
AGENT2_TOLERANCE = 0.05
W_MAX_FRACTION = 0.99


def interval(values: list[float]) -> dict:
    """``{"n", "mean", "std", "ci95": [low, high] or None}`` of the finite values."""
    values = [float(v) for v in values if v is not None and math.isfinite(v)]
    n = len(values)
    if n == 0:
        return {"n": 0, "mean": None, "std": None, "ci95": None}
    mean = sum(values) / n
    if n < 2:
        return {"n": 1, "mean": mean, "std": None, "ci95": None}
    from scipy import stats

    std = math.sqrt(sum((v - mean) ** 2 for v in values) / (n - 1))
    half = float(stats.t.ppf(0.975, n - 1)) * std / math.sqrt(n)
    return {"n": n, "mean": mean, "std": std, "ci95": [mean - half, mean + half]}


def summarize(plan, records: dict[str, dict]) -> dict:
    """The summary object written to ``summary.json``."""
    specs = list(plan.runs)
    ok = {s.run_id: records[s.run_id] for s in specs if records.get(s.run_id, {}).get("status") == "ok"}
    counts = {"planned": len(specs), "recorded": sum(s.run_id in records for s in specs)}
    for spec in specs:
        status = records.get(spec.run_id, {}).get("status")
        if status is not None:
            counts[status] = counts.get(status, 0) + 1
    two_arms = {"adaptive_off", "adaptive_on"} <= set(plan.sweep.arms)
    points = []
    by_point: dict[int, list] = {}
    for spec in specs:
        by_point.setdefault(spec.point, []).append(spec)
    for point in range(plan.points):
        group = by_point[point]
        entry = {"point": point, "axes": group[0].axes, "params": group[0].params,
                 "status": _status_counts(group, records)}
        entry.update(_group_stats(group, ok, plan.sweep.arms, two_arms))
        if plan.sweep.claims == "thesis" and two_arms:
            entry["claims"] = thesis_claims(entry, w_max=group[0].scenario.controller.w_max)
        points.append(entry)
    by_axis = {}
    for label in plan.axis_labels:
        groups: dict[str, list] = {}
        for spec in specs:
            groups.setdefault(json.dumps(spec.axes[label], sort_keys=True), []).append(spec)
        by_axis[label] = [{"value": json.loads(key), **_group_stats(group, ok, plan.sweep.arms, two_arms)}
                          for key, group in groups.items()]
    summary = {"sweep": str(plan.path), "name": plan.name, "axes": list(plan.axis_labels),
               "arms": list(plan.sweep.arms), "runs": counts, "points": points, "by_axis": by_axis}
    if plan.sweep.claims == "thesis" and two_arms:
        verdicts = [p["claims"]["all"] for p in points if p["claims"]["all"] is not None]
        summary["claims_hold_at"] = f"{sum(verdicts)} of {len(points)} points" + (
            f" ({len(points) - len(verdicts)} without enough runs)" if len(verdicts) < len(points) else "")
    return summary


def _status_counts(group, records) -> dict:
    counts: dict[str, int] = {}
    for spec in group:
        status = records.get(spec.run_id, {}).get("status", "pending")
        counts[status] = counts.get(status, 0) + 1
    return counts


def _group_stats(group, ok: dict, arms, two_arms: bool) -> dict:
    """Per arm and agent, the interval of every metric; with both arms, the paired on/off ratios."""
    stats: dict = {"arms": {}}
    for arm in arms:
        values: dict[str, dict[str, list]] = {}
        for spec in group:
            if spec.arm == arm and spec.run_id in ok:
                for agent, metrics in ok[spec.run_id]["metrics"]["agents"].items():
                    for metric, value in metrics.items():
                        values.setdefault(agent, {}).setdefault(metric, []).append(value)
        stats["arms"][arm] = {agent: {m: interval(v) for m, v in metrics.items()} for agent, metrics in values.items()}
    if two_arms:
        pairs: dict = {}
        on_runs = {(s.point, s.repetition): s for s in group if s.arm == "adaptive_on" and s.run_id in ok}
        for spec in group:
            if spec.arm != "adaptive_off" or spec.run_id not in ok:
                continue
            partner = on_runs.get((spec.point, spec.repetition))
            if partner is None:
                continue
            off, on = ok[spec.run_id]["metrics"]["agents"], ok[partner.run_id]["metrics"]["agents"]
            for agent in off:
                for metric in RATIO_METRICS:
                    a, b = off[agent].get(metric), on.get(agent, {}).get(metric)
                    if a is not None and b is not None and a > 0:
                        pairs.setdefault(agent, {}).setdefault(metric, []).append(b / a)
        stats["ratio_on_off"] = {agent: {m: interval(v) for m, v in metrics.items()} for agent, metrics in pairs.items()}
    return stats


def thesis_claims(entry: dict, *, w_max: float) -> dict:
    """The Sec. 2.6 claims at one point (None where the runs needed are missing)."""
    ratio = {agent: (entry["ratio_on_off"].get(agent, {}).get(PLOT_METRIC) or {}).get("mean")
             for agent in ("agent1", "agent2", "agent3")}
    on = entry["arms"].get("adaptive_on", {})
    weight = {agent: ((on.get(agent) or {}).get("max_weight_norm") or {}).get("mean") for agent in ("agent1", "agent3")}

    def known(*values):
        return all(v is not None for v in values)

    claims = {
        "agent1_improves": ratio["agent1"] < 1.0 if known(ratio["agent1"]) else None,
        "agent3_improves_most": (ratio["agent3"] < min(1.0, ratio["agent1"])) if known(ratio["agent1"], ratio["agent3"]) else None,
        "agent2_unchanged": abs(ratio["agent2"] - 1.0) <= AGENT2_TOLERANCE if known(ratio["agent2"]) else None,
        "weights_reach_w_max": (min(weight.values()) >= W_MAX_FRACTION * w_max) if known(*weight.values()) else None,
    }
    verdicts = list(claims.values())
    claims["all"] = None if None in verdicts else all(verdicts)
    return claims


def write_summary(out: str | Path, plan, records: dict[str, dict]) -> list[Path]:
    """Write ``summary.json`` and, with both arms and a numeric first axis, ``ratio.png``."""
    out = Path(out)
    summary = summarize(plan, records)
    written = [write_text_atomic(out / "summary.json", json.dumps(summary, indent=2, allow_nan=False) + "\n")]
    figure = plot_ratio(out / "ratio.png", plan, summary)
    if figure is not None:
        written.append(figure)
    return written


def plot_ratio(path: Path, plan, summary: dict) -> Path | None:
    """RMS(y - y_r) on/off against the first axis: one colour per agent, one line style per value
    of the other axes; error bars are the 95 % intervals (with repetitions)."""
    if not plan.axis_labels or "ratio_on_off" not in (summary["points"][0] if summary["points"] else {}):
        return None
    first = plan.axis_labels[0]
    xs = [p["axes"][first] for p in summary["points"]]
    if not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in xs):
        return None
    try:
        import matplotlib
    except ImportError:
        return None
    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    agents = sorted({a for p in summary["points"] for a in p["ratio_on_off"]})
    if not agents:
        return None
    others: dict[str, list] = {}
    for point in summary["points"]:
        rest = ", ".join(f"{k}={v}" for k, v in point["axes"].items() if k != first)
        others.setdefault(rest, []).append(point)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    styles = ["-", "--", ":", "-."]
    markers = ["o", "s", "^", "D", "v", "P", "X"]
    figure, axis = plt.subplots(figsize=(9.0, 4.5))
    sampled = plan.sweep.method != "grid"
    for a_index, agent in enumerate(agents):
        for o_index, (rest, points) in enumerate(others.items()):
            data = [(p["axes"][first], p["ratio_on_off"].get(agent, {}).get(PLOT_METRIC)) for p in points]
            data = sorted((x, s) for x, s in data if s is not None and s["mean"] is not None)
            if not data:
                continue
            x = [d[0] for d in data]
            y = [d[1]["mean"] for d in data]
            err = [[m - (s["ci95"] or [m, m])[0] for m, (_, s) in zip(y, data)],
                   [(s["ci95"] or [m, m])[1] - m for m, (_, s) in zip(y, data)]]
            label = agent + (f" ({rest})" if rest and len(others) > 1 and not sampled else "")
            axis.errorbar(x, y, yerr=err, color=colours[a_index % len(colours)],
                          linestyle="none" if sampled else styles[o_index % len(styles)],
                          marker=markers[o_index % len(markers)] if not sampled else "o", capsize=3,
                          label=label if (o_index == 0 or not sampled) else None)
    axis.axhline(1.0, color="0.5", linewidth=0.8)
    first_axis = plan.sweep.axes[0]
    axis.set_xlabel(first if first == first_axis.key_paths[0] else f"{first} ({first_axis.key_paths[0]})")
    axis.set_ylabel("RMS(y - y_r): adaptive on / off")
    axis.set_title(f"sweep {plan.name}: below 1 = adaptation helps")
    axis.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5), frameon=False)
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_name(f".{path.name}.tmp.png")
    figure.savefig(temporary, dpi=120)
    plt.close(figure)
    import os

    os.replace(temporary, path)
    return path


def format_summary_table(summary: dict) -> str:
    """Per point, the mean on/off ratio of RMS(y - y_r) per agent (and the claims' verdict)."""
    points = summary["points"]
    if not points or "ratio_on_off" not in points[0]:
        return f"runs: {summary['runs']}"
    agents = sorted({a for p in points for a in p["ratio_on_off"]} | {a for p in points for arm in p["arms"].values() for a in arm})
    head = ["point"] + [f"{a} on/off" for a in agents] + (["claims"] if "claims" in points[0] else [])
    rows = []
    for p in points:
        cells = [", ".join(f"{k}={v}" for k, v in p["axes"].items()) or "-"]
        for agent in agents:
            s = p["ratio_on_off"].get(agent, {}).get(PLOT_METRIC)
            cells.append("-" if s is None or s["mean"] is None else f"{s['mean']:.3f}")
        if "claims" in p:
            verdict = p["claims"]["all"]
            cells.append("?" if verdict is None else ("hold" if verdict else "fail: " + ", ".join(
                k for k, v in p["claims"].items() if k != "all" and v is False)))
        rows.append(cells)
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(head)]
    lines = ["RMS(y - y_r) adaptive on / off (mean over repetitions; - = no ok pair or a zero off value):",
             "  ".join(h.ljust(w) for h, w in zip(head, widths))]
    lines += ["  ".join(c.ljust(w) for c, w in zip(row, widths)).rstrip() for row in rows]
    if "claims_hold_at" in summary:
        lines.append(f"thesis claims hold at {summary['claims_hold_at']}")
    return "\n".join(lines)
