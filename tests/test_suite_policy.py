"""A learning-environment policy on a suite's leaderboard (mjbench.suite.policies.add_policy).

The independent check: the thesis law without adaptation, wrapped as a policy
(mjbench.envs.LawPolicy) and run through parallel_env on the suite's baseline scenarios, is the
baseline itself, so its row's ratios against the baseline must be 1; a policy that does nothing
useful must not be.
"""

import json
from pathlib import Path

import pytest

pytest.importorskip("pettingzoo")

from mjbench.cli import main  # noqa: E402
from mjbench.envs.policy import LawPolicy  # noqa: E402
from mjbench.errors import MjbenchInputError  # noqa: E402
from mjbench.suite.policies import add_policy  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
SUITE = """name: tiny
description: one scenario, two laws, one seed
duration: 12.0
seeds: [0]
initial_angle_jitter_rad: 0.002
baseline: adaptive_off
scenarios:
  - {name: paper, scenario: PAPER}
laws: [adaptive_off, adaptive_on]
"""


@pytest.fixture(scope="module")
def suite_folder(tmp_path_factory):
    root = tmp_path_factory.mktemp("suite_policy")
    path = root / "tiny.yaml"
    path.write_text(SUITE.replace("PAPER", str(REPO / "scenarios" / "paper.yaml")))
    return path, root / "out"


def test_the_baseline_law_as_a_policy_is_the_baseline(suite_folder, capsys):
    path, out = suite_folder
    with pytest.raises(MjbenchInputError, match="baseline's runs are not recorded"):
        add_policy(path, out, "thesis_policy", lambda env: LawPolicy(env, "thesis"), env_options={"message": "action"})
    assert main(["suite", str(path), "--out", str(out)]) == 0
    board = add_policy(path, out, "thesis_policy", lambda env: LawPolicy(env, "thesis"), env_options={"message": "action"})
    row = board["laws"]["thesis_policy"]
    assert row["information"] == "local"
    for key in ("rms_tracking_error_ratio", "rms_pendulum_angle_ratio"):
        assert row["summary"][key]["mean"] == pytest.approx(1.0, abs=1e-6), key
    assert board["laws"]["adaptive_on"]["summary"]["rms_reference_error_ratio"]["mean"] < 0.95
    written = json.loads((out / "leaderboard.json").read_text())
    assert set(written["laws"]) == {"adaptive_off", "adaptive_on", "thesis_policy"}
    assert "thesis_policy" in (out / "leaderboard.md").read_text() and (out / "report.html").is_file()
    records = [json.loads(line) for line in (out / "runs.jsonl").read_text().splitlines()]
    assert [r["run_id"] for r in records if r["arm"] == "thesis_policy"] == ["paper__thesis_policy__s0"]


def test_done_episodes_are_not_run_again_and_labels_do_not_clash(suite_folder):
    path, out = suite_folder
    lines = []
    add_policy(path, out, "thesis_policy", lambda env: LawPolicy(env, "thesis"), env_options={"message": "action"},
               log=lines.append)
    assert not any("__thesis_policy__" in line for line in lines)
    with pytest.raises(MjbenchInputError, match="already a law"):
        add_policy(path, out, "adaptive_on", lambda env: LawPolicy(env, "thesis"))


def test_a_zero_voltage_policy_is_not_the_baseline(suite_folder):
    path, out = suite_folder
    board = add_policy(path, out, "zero", lambda env: (lambda observations, infos: {a: 0.0 for a in observations}),
                       log=lambda line: None)
    summary = board["laws"]["zero"]["summary"]
    assert summary["monitor_failures"]["mean"] >= 1  # with no voltage the pendulums fall
