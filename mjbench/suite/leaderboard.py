"""The leaderboard of a suite: per law, its metrics per scenario, a summary against the baseline and a rank.

For every run r (a scenario and a seed) of a law and the baseline's run with the same scenario
and seed (default: Table 2.1 without adaptation, ``adaptive_off``):

* ``rms_tracking_error_ratio``   mean over agents of RMS(y_i - y0) / baseline's (law-independent)
* ``rms_reference_error_ratio``  mean over agents of RMS(y_i - y_ri) / baseline's, y_ri the
                                 reference the law reports (Table 2.1: its reference model's output;
                                 consensus: the neighbour average; centralized LQR: y0)
* ``rms_pendulum_angle_ratio``   mean over pendulum agents of RMS(theta_i) / baseline's
* ``control_energy_v2_s``        sum over agents of int u_i^2 dt over the analysis window
* ``saturated_fraction``         mean over agents of the fraction of samples at the DAC limit
* ``safety_interventions_time_s``       with the safety filter on (``safety.filter``): its time active,
* ``safety_interventions_integral_v_s`` summed over agents (s), and the integral of |u_filtered - u_law| (V s);
                                 None without a filter, and then the columns are left out
* ``monitor_failures``           pendulum-limit, end-stop and cart-contact events of the run
                                 (count, :data:`FAILURE_EVENTS`), plus 1 if the run did not
                                 complete (stopped, diverged, failed)

and per law over its runs

* ``score``                      the objective (:mod:`mjbench.suite.objective`): the mean of
                                 score_r, FAILURE_PENALTY for a failed run, else its
                                 ``rms_tracking_error_ratio``
* ``failed_run_fraction``        the fraction of its runs that failed (:func:`~mjbench.suite.objective.run_failed`)

each as ``{"n", "mean", "std", "ci95", "interval"}`` over the runs (scenarios whose runs do not
depend on the seed count once); ``interval`` names how ``ci95`` was made (:data:`INTERVALS`):
``student_t`` for the means of unbounded quantities, ``wilson`` for the failed-run fraction (a
count out of n), ``bootstrap`` (percentile, of the mean, seeded) for the score, the saturated
fraction and the failure count, so that those never leave the range of their data. A run without
metrics (it raised) contributes to ``monitor_failures``, ``score`` and ``failed_run_fraction`` only.

Each law gets a ``rank`` (1 = best) by :func:`mjbench.suite.objective.rank_key` of its mean
failures per run, mean score and mean control energy; equal keys share a rank (1, 2, 2, 4).
"""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path

from mjbench.adverse.kinds import ONSET_KINDS
from mjbench.io.atomic import write_text_atomic
from mjbench.suite.objective import OBJECTIVE_TEXT, RANK_RULE_TEXT, rank_key, run_failed, run_score
from mjbench.sweep.summary import interval

SUMMARY_KEYS = ("rms_tracking_error_ratio", "rms_reference_error_ratio", "rms_pendulum_angle_ratio",
                "control_energy_v2_s", "saturated_fraction", "monitor_failures")
SAFETY_KEYS = ("safety_interventions_time_s", "safety_interventions_integral_v_s")  # None without a filter
LAW_KEYS = ("score", "failed_run_fraction")  # per law, from the runs' summaries (module docstring)
FAILURE_EVENTS = ONSET_KINDS
BOOTSTRAP_RESAMPLES = 2000
BOOTSTRAP_SEED = 0
# how each summary item's ci95 is made (its "interval" key)
INTERVALS = {
    "score": "bootstrap",
    "failed_run_fraction": "wilson",
    "rms_tracking_error_ratio": "student_t",
    "rms_reference_error_ratio": "student_t",
    "rms_pendulum_angle_ratio": "student_t",
    "control_energy_v2_s": "student_t",
    "saturated_fraction": "bootstrap",
    "monitor_failures": "bootstrap",
    "safety_interventions_time_s": "student_t",
    "safety_interventions_integral_v_s": "student_t",
}
INTERVAL_TEXT = {
    "student_t": "Student-t 95 % interval of the mean",
    "wilson": "Wilson score 95 % interval of the failed-run count out of n (inside [0, 1])",
    "bootstrap": (f"percentile bootstrap 95 % interval of the mean ({BOOTSTRAP_RESAMPLES} resamples, "
                  f"numpy default_rng({BOOTSTRAP_SEED}); inside the data's [min, max])"),
}
TITLES = {
    "score": "score",
    "failed_run_fraction": "failed runs",
    "rms_tracking_error_ratio": "RMS(y-y0) / base",
    "rms_reference_error_ratio": "RMS(y-yr) / base",
    "rms_pendulum_angle_ratio": "RMS theta / base",
    "control_energy_v2_s": "energy [V^2 s]",
    "saturated_fraction": "saturated",
    "monitor_failures": "failures",
    "safety_interventions_time_s": "filter active [s]",
    "safety_interventions_integral_v_s": "filter int|du| [V s]",
}


def _finite(values) -> list[float]:
    return [float(v) for v in values if v is not None and math.isfinite(v)]


def t_interval(values) -> dict:
    """The mean with its Student-t 95 % interval (:func:`mjbench.sweep.summary.interval`; null for n < 2)."""
    return {**interval(values), "interval": "student_t"}


def wilson_interval(failed: int, n: int) -> dict:
    """The fraction failed / n with its Wilson score 95 % interval, inside [0, 1]; null for n = 0.
    ``std`` is the sample standard deviation of the n zeros and ones; ``count`` is ``failed``."""
    if n == 0:
        return {"n": 0, "mean": None, "std": None, "ci95": None, "interval": "wilson", "count": 0}
    from scipy.stats import norm

    z = float(norm.ppf(0.975))
    p = failed / n
    denominator = 1.0 + z * z / n
    center = (p + z * z / (2 * n)) / denominator
    half = z / denominator * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    low, high = (0.0 if failed == 0 else max(0.0, center - half)), (1.0 if failed == n else min(1.0, center + half))
    std = math.sqrt(failed * (n - failed) / (n * (n - 1))) if n > 1 else None
    return {"n": n, "mean": p, "std": std, "ci95": [low, high], "interval": "wilson", "count": failed}


def bootstrap_interval(values, resamples: int = BOOTSTRAP_RESAMPLES, seed: int = BOOTSTRAP_SEED) -> dict:
    """The mean with a percentile bootstrap 95 % interval of it (``numpy.random.default_rng(seed)``,
    ``resamples`` resamples), clipped to [min, max] of the finite values; [v, v] when they are all
    equal; null for n < 2."""
    import numpy as np

    values = _finite(values)
    n = len(values)
    if n == 0:
        return {"n": 0, "mean": None, "std": None, "ci95": None, "interval": "bootstrap"}
    mean = sum(values) / n
    low, high = min(values), max(values)
    mean = min(max(mean, low), high)
    if n < 2:
        return {"n": 1, "mean": mean, "std": None, "ci95": None, "interval": "bootstrap"}
    std = math.sqrt(sum((v - mean) ** 2 for v in values) / (n - 1))
    if low == high:
        return {"n": n, "mean": low, "std": 0.0, "ci95": [low, high], "interval": "bootstrap"}
    data = np.asarray(values)
    rng = np.random.default_rng(seed)
    means = data[rng.integers(0, n, size=(resamples, n))].mean(axis=1)
    q_low, q_high = (float(q) for q in np.percentile(means, [2.5, 97.5]))
    return {"n": n, "mean": mean, "std": std, "ci95": [min(max(q_low, low), high), min(max(q_high, low), high)],
            "interval": "bootstrap"}


INTERVAL_FUNCTIONS = {"student_t": t_interval, "bootstrap": bootstrap_interval}


def law_summary(run_summaries: list[dict]) -> dict:
    """The summary of one law from its runs' :func:`run_summary` values: ``score``,
    ``failed_run_fraction`` and every SUMMARY_KEYS item, each with its interval (module docstring)."""
    failed = sum(run_failed(s) for s in run_summaries)
    out = {"score": bootstrap_interval([run_score(s) for s in run_summaries]),
           "failed_run_fraction": wilson_interval(failed, len(run_summaries))}
    for key in SUMMARY_KEYS:
        out[key] = INTERVAL_FUNCTIONS[INTERVALS[key]]([s[key] for s in run_summaries])
    for key in SAFETY_KEYS:
        values = [s.get(key) for s in run_summaries]
        if any(v is not None for v in values):
            out[key] = INTERVAL_FUNCTIONS[INTERVALS[key]](values)
    return out


def _safety_keys(board: dict) -> tuple[str, ...]:
    """The safety-filter columns, where some law's runs had the filter on."""
    return tuple(k for k in SAFETY_KEYS if any(k in entry["summary"] for entry in board["laws"].values()))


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
    totals = record.get("safety_filter")
    if totals:
        out["safety_interventions_time_s"] = totals["interventions_time_s"]
        out["safety_interventions_integral_v_s"] = totals["interventions_integral_v_s"]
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
        scenarios, summaries = {}, []
        for name in scenario_names(plan):
            runs = [r for r in plan.runs if r.scenario_name == name and r.arm == arm.label]
            seeds, statuses = {}, {}
            for run in runs:
                record = by_key.get((name, arm.label, run.seed))
                if record is None:
                    continue
                statuses[str(run.seed)] = record.get("status")
                if record.get("metrics"):
                    seeds[str(run.seed)] = record["metrics"]
                summaries.append(run_summary(record, by_key.get((name, baseline, run.seed))))
            scenarios[name] = _averaged(seeds, statuses)
        laws[arm.label] = {
            "law": arm.law,
            "settings": arm.settings,
            "adaptation": arm.adaptation,
            "information": information.get(arm.label) or getattr(cls, "information", "local"),
            "scenarios": scenarios,
            "summary": law_summary(summaries),
        }
    for label, rank in ranks(laws).items():
        laws[label]["rank"] = rank
    return {"suite": plan.name, "split": getattr(plan, "split", "all"), "baseline": baseline, "seeds": plan_seeds(plan),
            "seeded_scenarios": plan.seeded, "rank_rule": RANK_RULE_TEXT, "objective": OBJECTIVE_TEXT,
            "intervals": {key: INTERVAL_TEXT[INTERVALS[key]] for key in INTERVALS}, "laws": laws}


def scenario_names(plan) -> list[str]:
    """The plan's scenarios in order (variants expanded; the suite's entries for a plain plan object)."""
    names = getattr(plan, "scenario_names", ())
    return list(names) if names else [entry.name for entry in plan.suite.scenarios]


def plan_seeds(plan) -> list[int]:
    seeds = getattr(plan, "seeds", None)
    return list(seeds) if isinstance(seeds, list) else list(plan.suite.seeds)


def law_rank_key(entry: dict) -> tuple:
    """:func:`mjbench.suite.objective.rank_key` of one law of the board: the fraction of its runs
    that failed, its score, its energy."""
    summary = entry["summary"]
    return rank_key(summary["failed_run_fraction"]["mean"], summary["score"]["mean"], summary["control_energy_v2_s"]["mean"])


def ranks(laws: dict) -> dict[str, int]:
    """label -> rank (1 = best) by :func:`law_rank_key`; equal keys share the rank (competition
    ranking: 1, 2, 2, 4)."""
    keys = {label: law_rank_key(entry) for label, entry in laws.items()}
    ordered = sorted(keys.values())
    return {label: ordered.index(key) + 1 for label, key in keys.items()}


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
    """Law labels by rank (best first; equal ranks in the suite's law order). A board without
    ranks (a leaderboard.json of an older mjbench): by mean tracking-error ratio, laws without it last."""
    laws = board["laws"]
    if all("rank" in entry for entry in laws.values()):
        return sorted(laws, key=lambda label: laws[label]["rank"])  # stable: ties keep the law order

    def key(label):
        mean = laws[label]["summary"]["rms_tracking_error_ratio"]["mean"]
        return (mean is None, mean if mean is not None else 0.0)
    return sorted(laws, key=key)


def _digits(key: str) -> int:
    return 2 if key in ("control_energy_v2_s", "monitor_failures") else 3


def _failed_cell(item: dict) -> str:
    if not item["n"]:
        return "-"
    return f"{item['count']}/{item['n']} " + _cell({"item": item}, "item")


def interval_notes(board: dict) -> str:
    """One line: how each column's interval was made."""
    by_kind: dict[str, list[str]] = {}
    for key, kind in INTERVALS.items():
        if key in SAFETY_KEYS and key not in _safety_keys(board):
            continue
        by_kind.setdefault(kind, []).append(TITLES[key])
    return "intervals (95 %): " + "; ".join(f"{', '.join(titles)}: {INTERVAL_TEXT[kind]}" for kind, titles in by_kind.items())


def leaderboard_markdown(board: dict) -> str:
    """The summary as a Markdown table, by rank; centralized laws are marked; under it the rank
    rule and how each column's interval was made."""
    extra = _safety_keys(board)
    head = (["rank", "law", TITLES["score"], TITLES["failed_run_fraction"]] + [TITLES[k] for k in SUMMARY_KEYS + extra]
            + ["runs"])
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for label in ranked(board):
        entry = board["laws"][label]
        tag = " (centralized)" if entry["information"] == "global" else ""
        s = entry["summary"]
        cells = ([str(entry["rank"]), f"{label}{tag}", _cell(s, "score"), _failed_cell(s["failed_run_fraction"])]
                 + [_cell(s, k, digits=_digits(k)) if k in s else "-" for k in SUMMARY_KEYS + extra]
                 + [str(s["monitor_failures"]["n"])])
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", board.get("rank_rule", RANK_RULE_TEXT) + f"; score: {board.get('objective', OBJECTIVE_TEXT)}.", "",
              interval_notes(board) + "."]
    return "\n".join(lines) + "\n"


def leaderboard_csv(board: dict) -> str:
    keys = LAW_KEYS + SUMMARY_KEYS + _safety_keys(board)
    columns = ["rank", "law", "law_name", "information"] + [f"{k}_{part}" for k in keys for part in ("mean", "low", "high", "n")]
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(columns)
    for label in ranked(board):
        entry = board["laws"][label]
        row = [str(entry["rank"]), label, entry["law"], entry["information"]]
        for key in keys:
            item = entry["summary"].get(key) or {"mean": None, "ci95": None, "n": 0}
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
    return _save_figure(fig, path)


def pareto_front(points: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """The points no other point beats on both coordinates (minimizing both), by increasing x."""
    front = []
    for x, y in sorted(points):
        if not front or y < front[-1][1]:  # sorted by x, then y: only a lower y is not dominated
            front.append((x, y))
    return front


def _save_figure(fig, path: Path) -> Path:
    import matplotlib.pyplot as plt

    from mjbench.io.figures import save_figure

    return save_figure(fig, path, dpi=110)


def plot_tradeoff(board: dict, path: Path) -> Path:
    """Two panels, one point per law with its 95 % intervals as error bars in both directions:
    (a) RMS(y - y0) ratio against control energy, (b) RMS(y - y0) ratio against RMS(theta) ratio.
    Laws that failed in any run are red crosses labelled with their failed-run fraction,
    centralized laws are diamonds; the step line is the Pareto front (lower is better on both
    axes) of the laws without a failed run."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    baseline = board["baseline"]
    order = ranked(board)
    x_key = "rms_tracking_error_ratio"
    panels = (("control_energy_v2_s", "control energy [V^2 s] (sum over agents)", "(a) tracking against control energy"),
              ("rms_pendulum_angle_ratio", f"RMS(theta) / {baseline} (pendulum agents)", "(b) tracking against pendulum angle"))
    fig, axes = plt.subplots(1, 2, figsize=(13, 5.6))

    def value(item):
        mean = item.get("mean")
        if mean is None or not math.isfinite(mean):
            return None, (0.0, 0.0)
        low, high = item["ci95"] if item.get("ci95") is not None else (mean, mean)
        return mean, (max(mean - low, 0.0), max(high - mean, 0.0))

    for ax, (y_key, y_label, title) in zip(axes, panels):
        safe, missing = [], []
        for label in order:
            entry = board["laws"][label]
            summary = entry["summary"]
            x, x_err = value(summary[x_key])
            y, y_err = value(summary[y_key])
            if x is None or y is None:
                missing.append(label)
                continue
            failed = summary["failed_run_fraction"]
            centralized = entry["information"] == "global"
            failing = bool(failed.get("count"))
            if failing:
                style = dict(marker="X" if centralized else "x", color="#c44e52", markersize=10, mew=2.2)
            else:
                style = dict(marker="D" if centralized else "o", color="#dd8452" if centralized else "#4c72b0",
                             markersize=7, mec="k", mew=0.6)
                safe.append((x, y))
            ax.errorbar([x], [y], xerr=[[x_err[0]], [x_err[1]]], yerr=[[y_err[0]], [y_err[1]]], ls="none",
                        ecolor=style["color"], elinewidth=1.0, capsize=3, alpha=0.8, zorder=2)
            ax.plot([x], [y], ls="none", zorder=3, **style)
            text = f"#{entry['rank']} {label}" + (" (centralized)" if centralized else "")
            if failing:
                text += f"\nfailed {failed['count']}/{failed['n']} runs"
            ax.annotate(text, (x, y), xytext=(6, 5), textcoords="offset points", fontsize=8,
                        color="#8b1a1a" if failing else "#1d2330", zorder=4,
                        bbox=dict(boxstyle="round,pad=0.15", fc="white", ec="none", alpha=0.7))
        front = pareto_front(safe)
        if len(front) > 1:
            xs, ys = zip(*front)
            ax.step(xs, ys, where="post", color="#55a868", lw=1.6, zorder=1)
        elif front:
            ax.plot(*front[0], marker="o", ms=14, mfc="none", mec="#55a868", mew=1.6, ls="none", zorder=1)
        ax.axvline(1.0, color="k", lw=0.8, ls="--", zorder=0)
        if y_key == "rms_pendulum_angle_ratio":
            ax.axhline(1.0, color="k", lw=0.8, ls="--", zorder=0)
        ax.set_xlabel(f"RMS(y - y0) / {baseline} (mean over agents and runs)")
        ax.set_ylabel(y_label)
        ax.set_title(title + (f"; no value: {', '.join(missing)}" if missing else ""), fontsize=9)
        ax.grid(True, lw=0.4, alpha=0.5)
        ax.margins(0.15)
        ys = [board["laws"][l]["summary"][y_key]["mean"] for l in order]
        ys = [v for v in ys if v is not None and v > 0]
        if ys and max(ys) > 20 * min(ys):  # a failing law's swing would flatten every other point
            ax.set_yscale("log")
    legend = [Line2D([], [], marker="o", color="#4c72b0", mec="k", mew=0.6, ls="none", label="local, no failed run"),
              Line2D([], [], marker="D", color="#dd8452", mec="k", mew=0.6, ls="none", label="centralized, no failed run"),
              Line2D([], [], marker="x", color="#c44e52", mew=2.2, ls="none", label="failed in a run (X: centralized)"),
              Line2D([], [], color="#55a868", lw=1.6, label="Pareto front of the laws without failures"),
              Line2D([], [], color="k", lw=0.8, ls="--", label=f"{baseline} = 1")]
    fig.legend(handles=legend, loc="lower center", ncol=5, fontsize=8, frameon=False)
    fig.suptitle(f"suite {board['suite']}: trade-offs (95 % intervals as error bars; lower is better on every axis)",
                 fontsize=11)
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    return _save_figure(fig, path)


def write_leaderboard(out: Path, plan, records: dict, information: dict | None = None) -> list[Path]:
    """DIR/leaderboard.json, leaderboard.csv, leaderboard.md, leaderboard.png and tradeoff.png."""
    board = build_leaderboard(plan, records, information)
    out = Path(out)
    files = [out / "leaderboard.json", out / "leaderboard.csv", out / "leaderboard.md"]
    write_text_atomic(files[0], json.dumps(board, indent=1, allow_nan=False, default=str) + "\n")
    write_text_atomic(files[1], leaderboard_csv(board))
    write_text_atomic(files[2], f"# suite {plan.name}: leaderboard (ratios against {board['baseline']})\n\n"
                      + leaderboard_markdown(board))
    files.append(plot_leaderboard(board, out / "leaderboard.png"))
    files.append(plot_tradeoff(board, out / "tradeoff.png"))
    return files
