"""The one resumable-run loop (mjbench/sweep/run.py run_recorded) as a suite meets it: --limit,
lost runs run again, failed ones with --retry-failed, a progress bar, the leaderboard of what
is recorded. (Interrupted and resumed with real signals: tests/test_signals.py.)"""

from __future__ import annotations

import json
import textwrap
from pathlib import Path

import pytest

from mjbench.cli import main

REPO = Path(__file__).resolve().parents[1]
PAPER = REPO / "scenarios" / "paper.yaml"


@pytest.fixture
def suite(tmp_path) -> Path:
    path = tmp_path / "suite.yaml"
    path.write_text(textwrap.dedent(f"""\
        name: loop
        seeds: [0, 1]
        initial_angle_jitter_rad: 0.002
        baseline: adaptive_off
        scenarios:
          - {{name: paper, scenario: {PAPER}, set: {{duration: 3, analysis.window_start_s: 1}}}}
        laws: [adaptive_off, adaptive_on]
        """))
    return path


def _records(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / "runs.jsonl").read_text().splitlines()]


def _suite(*args) -> int:
    return main(["suite", *map(str, args), "--jobs", "1", "--no-report"])


def test_suite_limit_runs_that_many_and_the_next_call_goes_on(suite, tmp_path, capsys):
    out = tmp_path / "out"
    assert _suite(suite, "--out", out, "--limit", "3") == 0
    printed = capsys.readouterr().out
    assert printed.count("] run ") == 3 and "1 of 4 still to run" in printed
    board = json.loads((out / "leaderboard.json").read_text())  # the leaderboard of what is recorded
    assert set(board["laws"]) == {"adaptive_off", "adaptive_on"}
    first = _records(out)
    assert len(first) == 3
    assert _suite(suite, "--out", out, "--limit", "3") == 0
    printed = capsys.readouterr().out
    assert printed.count("] run ") == 1 and "skipped 3 already recorded; 0 of 4 still to run" in printed
    after = _records(out)
    assert after[:3] == first and len({r["run_id"] for r in after}) == 4


def test_suite_limit_below_one_is_refused_in_one_line(suite, tmp_path, capsys):
    assert _suite(suite, "--out", tmp_path / "out", "--limit", "0") == 2
    assert capsys.readouterr().err.strip() == "mjbench suite: error: --limit 0: give a number of runs >= 1"
    assert not (tmp_path / "out").exists()


def test_a_lost_run_runs_again_and_a_failed_one_with_retry_failed(suite, tmp_path, capsys):
    out = tmp_path / "out"
    assert _suite(suite, "--out", out) == 0
    records = _records(out)
    lost, failed = dict(records[0], status="lost", error="killed"), dict(records[1], status="failed", error="boom")
    (out / "runs.jsonl").write_text("".join(json.dumps(r) + "\n" for r in [lost, failed] + records[2:]))
    capsys.readouterr()
    assert _suite(suite, "--out", out) == 0
    printed = capsys.readouterr().out
    assert printed.count("] run ") == 1 and f"run {lost['run_id']} ok" in printed
    assert _suite(suite, "--out", out, "--retry-failed") == 0
    printed = capsys.readouterr().out
    assert printed.count("] run ") == 1 and f"run {failed['run_id']} ok" in printed
    final = {r["run_id"]: r for r in _records(out)}  # the last record of an id wins
    assert {r["status"] for r in final.values()} == {"ok"}
    assert final[lost["run_id"]]["metrics"] == records[0]["metrics"]  # the same run, the same numbers


def test_the_loop_shows_a_progress_bar_of_the_plan(suite, tmp_path, capsys):
    from mjbench.suite.plan import load_suite_plan
    from mjbench.suite.run import run_suite

    plan = load_suite_plan(suite, split="all")
    result = run_suite(plan, tmp_path / "out", jobs=1, limit=2, progress=True)
    err = capsys.readouterr().err
    assert "suite loop" in err and "2/4" in err
    assert len(result.ran) == 2 and result.remaining == 2
