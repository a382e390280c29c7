"""The leaderboard's rank, score, failure count and intervals (mjbench.suite.leaderboard with
mjbench.suite.objective), on hand-made plans and records: no simulation.

A plan here has one scenario ``s`` with seeds 0..n-1 and a baseline ``base`` whose every run
tracks with RMS(y - y0) = 1 m on each agent, so a law's run with RMS t has the ratio t.
"""

from __future__ import annotations

import csv
import io
import json
import math
from types import SimpleNamespace

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mjbench.adverse.kinds import ONSET_KINDS
from mjbench.suite import leaderboard as lb
from mjbench.suite.objective import FAILURE_PENALTY, RANK_RULE_TEXT, OBJECTIVE_TEXT

AGENTS = ("agent1", "agent2", "agent3")
Z = 1.959963984540054  # scipy.stats.norm.ppf(0.975)


def run(tracking=1.0, *, energy=30.0, angle=0.01, saturated=0.0, events=None, status="ok"):
    """One run's record: every agent with RMS(y - y0) = ``tracking``, the energy split evenly."""
    agents = {a: {"rms_tracking_error_m": tracking, "rms_reference_error_m": tracking,
                  "rms_pendulum_angle_rad": None if a == "agent2" else angle, "max_abs_voltage_v": 1.0,
                  "max_weight_norm": None, "control_energy_v2_s": energy / len(AGENTS),
                  "saturated_fraction": saturated} for a in AGENTS}
    return {"status": status, "events": dict(events or {}),
            "metrics": {"window_s": [10.0, 20.0], "agents": agents} if status in ("ok", "stopped") else None}


def plan_of(laws: dict[str, list[dict]]):
    """(plan, records) of laws {label: [record per seed]} and a baseline of ratio 1 everywhere."""
    n = len(next(iter(laws.values())))
    assert all(len(runs) == n for runs in laws.values())
    all_laws = {"base": [run() for _ in range(n)], **laws}
    arms = tuple(SimpleNamespace(label=label, law="thesis", settings={}, adaptation=None) for label in all_laws)
    runs, records = [], {}
    for label, law_runs in all_laws.items():
        for seed, record in enumerate(law_runs):
            run_id = f"s__{label}__s{seed}"
            runs.append(SimpleNamespace(run_id=run_id, scenario_name="s", arm=label, seed=seed))
            records[run_id] = {"run_id": run_id, "scenario_name": "s", "arm": label, "seed": seed, **record}
    plan = SimpleNamespace(name="hand", arms=arms, runs=tuple(runs), seeded={"s": True},
                           suite=SimpleNamespace(baseline="base", scenarios=(SimpleNamespace(name="s"),),
                                                 seeds=tuple(range(n))))
    return plan, records


def board_of(laws: dict[str, list[dict]], information: dict | None = None) -> dict:
    """The leaderboard of :func:`plan_of`'s plan."""
    return lb.build_leaderboard(*plan_of(laws), information)


def rank(board, label):
    return board["laws"][label]["rank"]


# ----------------------------------------------------------------------------- the rank


def test_the_best_ratio_with_one_failed_run_ranks_below_a_safe_law():
    # "risky" tracks twice as well as "safe" but drops a pendulum in one of its 4 runs
    board = board_of({"risky": [run(0.5) for _ in range(3)] + [run(0.5, events={"pendulum_limit": 1})],
                      "safe": [run(0.9) for _ in range(4)]})
    assert board["laws"]["risky"]["summary"]["rms_tracking_error_ratio"]["mean"] == pytest.approx(0.5)
    assert rank(board, "safe") < rank(board, "risky")
    assert lb.ranked(board).index("safe") < lb.ranked(board).index("risky")
    risky = board["laws"]["risky"]["summary"]
    assert risky["score"]["mean"] == pytest.approx((3 * 0.5 + FAILURE_PENALTY) / 4)
    assert risky["failed_run_fraction"]["mean"] == 0.25 and risky["failed_run_fraction"]["count"] == 1


def test_fewer_failed_runs_rank_above_more_even_with_a_worse_score_and_more_events():
    # "rare" fails in 1 run of 4 (with 5 events) and tracks poorly otherwise; "often" fails in 2
    # runs of 4 (one event each) and tracks well otherwise: "often" has the better score and
    # fewer failure events per run, "rare" the fewer failed runs, and ranks above
    rare = [run(12.0), run(12.0), run(12.0), run(0.9, events={"pendulum_limit": 5})]
    often = [run(0.5), run(0.5), run(0.5, events={"stop_contact": 1}), run(0.5, events={"pendulum_limit": 1})]
    board = board_of({"often": often, "rare": rare})
    s = {label: board["laws"][label]["summary"] for label in ("often", "rare")}
    assert s["often"]["score"]["mean"] < s["rare"]["score"]["mean"]
    assert s["often"]["monitor_failures"]["mean"] < s["rare"]["monitor_failures"]["mean"]
    assert s["rare"]["failed_run_fraction"]["mean"] == 0.25 and s["often"]["failed_run_fraction"]["mean"] == 0.5
    assert rank(board, "rare") < rank(board, "often")
    # and a law that never fails ranks above both, even when its tracking is worse than the penalty
    board = board_of({"often": often, "rare": rare, "poor": [run(12.0) for _ in range(4)]})
    assert board["laws"]["poor"]["summary"]["score"]["mean"] == pytest.approx(12.0)
    assert lb.ranked(board)[:2] == ["base", "poor"] and rank(board, "poor") == 2


def test_equal_failures_the_score_decides():
    board = board_of({"worse": [run(0.9, energy=10.0) for _ in range(3)],
                      "better": [run(0.8, energy=50.0) for _ in range(3)]})
    assert rank(board, "better") == 1 and rank(board, "worse") == 2 and rank(board, "base") == 3
    # the same with one failure each
    board = board_of({"worse": [run(0.9, energy=10.0), run(0.9), run(0.9, events={"cart_contact": 1})],
                      "better": [run(0.8, energy=50.0), run(0.8), run(0.8, events={"stop_contact": 1})]})
    assert rank(board, "base") == 1 and rank(board, "better") == 2 and rank(board, "worse") == 3


def test_equal_failures_and_score_the_energy_decides():
    board = board_of({"hungry": [run(0.8, energy=40.0) for _ in range(3)],
                      "frugal": [run(0.8, energy=20.0) for _ in range(3)]})
    summary = {label: board["laws"][label]["summary"] for label in ("hungry", "frugal")}
    assert summary["hungry"]["score"]["mean"] == summary["frugal"]["score"]["mean"]
    assert rank(board, "frugal") == 1 and rank(board, "hungry") == 2
    assert lb.ranked(board) == ["frugal", "hungry", "base"]


def test_exact_ties_share_a_rank_competition_style():
    same = [run(0.8, energy=20.0), run(0.7, energy=25.0)]
    board = board_of({"first": [run(0.5), run(0.5)], "twin_b": list(same), "twin_a": list(same)})
    ranks = {label: entry["rank"] for label, entry in board["laws"].items()}
    assert ranks == {"first": 1, "twin_b": 2, "twin_a": 2, "base": 4}
    assert all(isinstance(r, int) for r in ranks.values())
    assert lb.ranked(board) == ["first", "twin_b", "twin_a", "base"]  # ties in the suite's law order
    table = lb.leaderboard_markdown(board)
    assert "| 2 | twin_b |" in table and "| 2 | twin_a |" in table and "| 4 | base |" in table


def test_cart_contact_is_a_failure():
    assert lb.FAILURE_EVENTS is ONSET_KINDS and "cart_contact" in lb.FAILURE_EVENTS
    touching = run(0.5, events={"cart_contact": 2})
    assert lb.run_summary(touching, run())["monitor_failures"] == 2.0
    board = board_of({"touching": [run(0.5), touching], "apart": [run(0.9), run(0.9)]})
    summary = board["laws"]["touching"]["summary"]
    assert summary["failed_run_fraction"]["count"] == 1
    assert summary["score"]["mean"] == pytest.approx((0.5 + FAILURE_PENALTY) / 2)
    assert rank(board, "apart") < rank(board, "touching")


def test_an_incomplete_run_fails_and_a_run_without_metrics_scores_the_penalty():
    board = board_of({"crashed": [run(0.5), run(status="failed")], "stopped": [run(0.5), run(0.5, status="stopped")]})
    for label in ("crashed", "stopped"):
        summary = board["laws"][label]["summary"]
        assert summary["failed_run_fraction"]["count"] == 1 and summary["monitor_failures"]["mean"] == 0.5
        assert summary["score"]["mean"] == pytest.approx((0.5 + FAILURE_PENALTY) / 2)
    assert board["laws"]["crashed"]["summary"]["rms_tracking_error_ratio"]["n"] == 1


# ----------------------------------------------------------------------------- the intervals


def test_wilson_interval_of_no_failure_in_24_is_the_closed_form():
    item = lb.wilson_interval(0, 24)
    low, high = item["ci95"]
    assert item["mean"] == 0.0 and item["interval"] == "wilson"
    assert low == 0.0 and high == pytest.approx(Z ** 2 / (24 + Z ** 2), rel=1e-12)
    assert 0.1379 < high < 0.1380  # 0.138 to three digits
    # all failed: the mirror image
    low, high = lb.wilson_interval(24, 24)["ci95"]
    assert high == 1.0 and low == pytest.approx(24 / (24 + Z ** 2), rel=1e-12)
    # 3 of 10: the textbook formula
    p, n = 0.3, 10
    center = (p + Z ** 2 / (2 * n)) / (1 + Z ** 2 / n)
    half = Z / (1 + Z ** 2 / n) * math.sqrt(p * (1 - p) / n + Z ** 2 / (4 * n * n))
    assert lb.wilson_interval(3, 10)["ci95"] == pytest.approx([center - half, center + half], rel=1e-12)
    assert lb.wilson_interval(0, 0)["ci95"] is None


def test_a_safe_law_gets_the_wilson_interval_on_the_board():
    board = board_of({"safe": [run(0.9) for _ in range(24)]})
    item = board["laws"]["safe"]["summary"]["failed_run_fraction"]
    assert item["n"] == 24 and item["interval"] == "wilson"
    assert item["ci95"][0] == 0.0 and item["ci95"][1] == pytest.approx(Z ** 2 / (24 + Z ** 2))
    assert "0/24 0.000 [0.000, 0.138]" in lb.leaderboard_markdown(board)


def test_the_bootstrap_interval_of_a_constant_is_that_constant():
    for values, c in (([0.1] * 3, 0.1), ([0.0] * 24, 0.0), ([2.0] * 2, 2.0)):
        item = lb.bootstrap_interval(values)
        assert item["mean"] == c and item["ci95"] == [c, c] and item["interval"] == "bootstrap", values
    assert lb.bootstrap_interval([])["ci95"] is None and lb.bootstrap_interval([0.4])["ci95"] is None
    board = board_of({"calm": [run(0.9, saturated=0.0) for _ in range(4)]})
    for key in ("saturated_fraction", "monitor_failures"):
        assert board["laws"]["calm"]["summary"][key]["ci95"] == [0.0, 0.0]
    assert "-0.000" not in lb.leaderboard_markdown(board)


def test_the_bootstrap_is_seeded_and_inside_the_data():
    import numpy as np

    values = [0.0, 0.0, 0.0, 0.01, 0.3, 0.0]
    item = lb.bootstrap_interval(values)
    low, high = item["ci95"]
    assert 0.0 <= low < item["mean"] < high <= 0.3
    # the percentiles of 2000 resampled means drawn with numpy.random.default_rng(0), exactly
    values = [math.sin(k) ** 2 for k in range(15)]
    data = np.asarray(values)
    means = data[np.random.default_rng(0).integers(0, len(values), size=(2000, len(values)))].mean(axis=1)
    assert lb.bootstrap_interval(values)["ci95"] == pytest.approx(list(np.percentile(means, [2.5, 97.5])), rel=1e-12)
    assert lb.bootstrap_interval(values) == lb.bootstrap_interval(values)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.lists(st.floats(0.0, 1.0), min_size=1, max_size=3), min_size=0, max_size=30))
def test_a_saturation_interval_never_leaves_zero_one(per_run_agents):
    # per run: the agents' fractions at the DAC limit; the run's value is their mean
    summaries = [{**{key: None for key in lb.SUMMARY_KEYS}, "monitor_failures": 0.0, "rms_tracking_error_ratio": 1.0,
                  "saturated_fraction": sum(agents) / len(agents)} for agents in per_run_agents]
    item = lb.law_summary(summaries)["saturated_fraction"]
    assert item["interval"] == "bootstrap"
    if len(summaries) < 2:
        assert item["ci95"] is None
        return
    low, high = item["ci95"]
    values = [s["saturated_fraction"] for s in summaries]
    assert 0.0 <= low <= high <= 1.0
    assert min(values) <= low and high <= max(values)
    failed = lb.law_summary(summaries)["failed_run_fraction"]["ci95"]
    assert 0.0 <= failed[0] <= failed[1] <= 1.0


def test_every_summary_item_says_how_its_interval_was_made():
    board = board_of({"law": [run(0.8), run(0.9), run(0.7, events={"pendulum_limit": 1})]})
    summary = board["laws"]["law"]["summary"]
    assert list(summary) == list(lb.LAW_KEYS + lb.SUMMARY_KEYS)
    assert {key: item["interval"] for key, item in summary.items()} == {
        k: v for k, v in lb.INTERVALS.items() if k not in lb.SAFETY_KEYS}  # no filter: no safety columns
    assert lb.INTERVALS["rms_tracking_error_ratio"] == "student_t" and lb.INTERVALS["failed_run_fraction"] == "wilson"
    t = summary["rms_tracking_error_ratio"]  # mean +/- t_{0.975, 2} s / sqrt(3) of 0.8, 0.9, 0.7
    half = 4.302652729911275 * 0.1 / math.sqrt(3)
    assert t["n"] == 3 and t["ci95"] == pytest.approx([0.8 - half, 0.8 + half])


# ----------------------------------------------------------------------------- the tables and files


def test_markdown_csv_and_json_say_the_rank_and_its_rule(tmp_path):
    board = board_of({"risky": [run(0.5), run(0.5, events={"stop_contact": 1}), run(0.5)],
                      "safe": [run(0.9), run(0.8), run(0.85)]},
                     information={"safe": "global"})
    table = lb.leaderboard_markdown(board)
    lines = table.splitlines()
    assert lines[0].startswith("| rank | law | score | failed runs |")
    rows = [line for line in lines[2:] if line.startswith("| ")]
    assert [row.split(" | ")[1] for row in rows] == ["safe (centralized)", "base", "risky"]
    assert [row.split(" | ")[0] for row in rows] == ["| 1", "| 2", "| 3"]
    assert "| 3 | risky |" in table and "1/3 0.333 [" in table
    assert RANK_RULE_TEXT in table and "Wilson" in table and "bootstrap" in table and "Student-t" in table
    assert board["rank_rule"] == RANK_RULE_TEXT and board["objective"] == OBJECTIVE_TEXT
    parsed = list(csv.DictReader(io.StringIO(lb.leaderboard_csv(board))))
    assert [row["law"] for row in parsed] == ["safe", "base", "risky"] and [row["rank"] for row in parsed] == ["1", "2", "3"]
    assert float(parsed[2]["failed_run_fraction_mean"]) == pytest.approx(1 / 3)
    assert float(parsed[2]["score_mean"]) == pytest.approx((2 * 0.5 + FAILURE_PENALTY) / 3)
    assert float(parsed[2]["failed_run_fraction_high"]) <= 1.0


def test_write_leaderboard_writes_the_tradeoff_figure(tmp_path):
    laws = {"risky": [run(0.5), run(0.5, events={"stop_contact": 1}), run(0.55)],
            "safe": [run(0.9, energy=20.0), run(0.8, energy=22.0), run(0.85, energy=21.0)],
            "lqr": [run(0.7, energy=60.0, angle=0.005), run(0.72, energy=58.0, angle=0.006), run(0.71, energy=61.0)]}
    board = board_of(laws, information={"lqr": "global"})
    files = lb.write_leaderboard(tmp_path, *plan_of(laws), information={"lqr": "global"})
    assert [f.name for f in files] == ["leaderboard.json", "leaderboard.csv", "leaderboard.md", "leaderboard.png", "tradeoff.png"]
    assert (tmp_path / "tradeoff.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(tmp_path.glob(".*tmp*"))  # atomic: no temporary left
    written = json.loads((tmp_path / "leaderboard.json").read_text())
    assert {label: e["rank"] for label, e in written["laws"].items()} == {l: e["rank"] for l, e in board["laws"].items()}
    assert written["rank_rule"] == RANK_RULE_TEXT and set(written["intervals"]) == set(lb.INTERVALS)


def test_pareto_front():
    points = [(1.0, 5.0), (2.0, 3.0), (2.0, 4.0), (3.0, 3.5), (4.0, 1.0), (0.5, 9.0)]
    assert lb.pareto_front(points) == [(0.5, 9.0), (1.0, 5.0), (2.0, 3.0), (4.0, 1.0)]
    assert lb.pareto_front([]) == []


def test_an_old_board_without_ranks_is_ordered_by_tracking():
    board = board_of({"risky": [run(0.5), run(0.5, events={"stop_contact": 1})], "safe": [run(0.9), run(0.9)]})
    assert lb.ranked(board) == ["safe", "base", "risky"]
    for entry in board["laws"].values():
        del entry["rank"]
    assert lb.ranked(board) == ["risky", "safe", "base"]


def test_runs_behind_the_safety_filter_get_its_columns_and_others_do_not():
    from mjbench.sweep.outcome import finished_outcome

    report = {"interventions_episodes": 3, "agents": {
        "agent1": {"interventions_time_s": 0.5, "interventions_integral_v_s": 0.2, "min_end_margin_m": 0.1, "min_spacing_m": 0.05},
        "agent2": {"interventions_time_s": 0.25, "interventions_integral_v_s": 0.1, "min_end_margin_m": 0.3, "min_spacing_m": 0.04}}}
    outcome = finished_outcome({"window_s": [0, 1], "agents": {}, "safety_filter": report},
                               {"state": "completed", "reason": "", "time_s": 1.0}, 10)
    assert outcome["safety_filter"] == {"interventions_time_s": 0.75, "interventions_integral_v_s": pytest.approx(0.3),
                                        "interventions_episodes": 3, "min_end_margin_m": 0.1, "min_spacing_m": 0.04}
    assert "safety_filter" not in finished_outcome({"window_s": [0, 1], "agents": {}},
                                                   {"state": "completed", "reason": "", "time_s": 1.0}, 10)
    filtered = [dict(run(0.8), safety_filter={"interventions_time_s": t, "interventions_integral_v_s": 2 * t})
                for t in (1.0, 2.0, 3.0)]
    board = board_of({"law": filtered})
    item = board["laws"]["law"]["summary"]["safety_interventions_time_s"]
    assert item["mean"] == pytest.approx(2.0) and item["n"] == 3 and item["interval"] == "student_t"
    assert board["laws"]["law"]["summary"]["safety_interventions_integral_v_s"]["mean"] == pytest.approx(4.0)
    assert "filter active [s]" in lb.leaderboard_markdown(board)
    assert "safety_interventions_time_s_mean" in lb.leaderboard_csv(board)
    plain = board_of({"law": [run(0.8), run(0.9)]})
    assert "filter active" not in lb.leaderboard_markdown(plain) and "safety" not in lb.leaderboard_csv(plain)
