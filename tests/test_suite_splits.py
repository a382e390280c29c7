"""Suite files: train and test splits, per-split seeds, variants drawn from ranges, base:, built-in names.

The held-out rule is what makes a tuned law's report worth citing: the test split must hold
seeds and plants that tuning never saw. These tests read suite files only (no simulation)."""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np
import pytest

from mjbench.cli import main
from mjbench.errors import MjbenchInputError
from mjbench.suite.plan import expand_variants, load_suite_plan, read_suite

REPO = Path(__file__).resolve().parents[1]
SUITES = REPO / "scenarios" / "suites"
TUNED_LAWS = ("adaptive_on", "sigma_mod", "e_mod", "friction_comp", "consensus", "lqi", "dob", "super_twisting",
              "l1_adaptive", "learned", "lqr_centralized")


def write(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(textwrap.dedent(text))
    return path


def test_the_shipped_suite_holds_out_seeds_and_plants_from_tuning():
    train = load_suite_plan(SUITES / "thesis.yaml", split="train")
    test = load_suite_plan(SUITES / "thesis.yaml", split="test")
    assert len(train.scenario_names) >= 4 and len(test.scenario_names) >= 8 and len(test.seeds) >= 5
    assert not set(train.seeds) & set(test.seeds)
    assert not set(train.scenario_names) & set(test.scenario_names)
    assert {r.seed for r in train.runs} == set(train.seeds) and {r.seed for r in test.runs} == set(test.seeds)
    # fault kinds the train split never shows
    kinds = lambda plan: {f.kind for r in plan.runs for f in r.scenario.faults}  # noqa: E731
    assert {"actuator_deadzone", "link_delay", "link_cut", "sensor_noise"} <= kinds(test) - kinds(train)
    # the train split's shorter runs, the test split's full horizon
    assert {r.scenario.duration for r in train.runs} == {80.0} and {r.scenario.duration for r in test.runs} == {150.0}
    # plants drawn near the paper's: every drawn value inside its range, the variants differ
    entry = next(e for e in read_suite(SUITES / "thesis.yaml").scenarios if e.variants is not None)
    plants = [r for r in test.runs if r.scenario_name.startswith(entry.name + ".v") and r.arm == "adaptive_off" and r.seed == 10]
    assert len(plants) == entry.variants.count >= 4
    drawn = np.array([[r.scenario.uncertainty.friction.coulomb_n, r.scenario.uncertainty.friction.static_n,
                       r.scenario.uncertainty.cable.stiffness_n_per_m, r.scenario.uncertainty.cable.damping_n_s_per_m,
                       r.scenario.faults[0].std] for r in plants])
    ranges = np.array(list(entry.variants.ranges.values()))
    assert np.all(drawn >= ranges[:, 0]) and np.all(drawn <= ranges[:, 1])
    assert len({tuple(row) for row in drawn}) == len(plants)
    paper = next(r for r in test.runs if r.scenario_name == "paper" and r.arm == "adaptive_off" and r.seed == 10)
    assert not any(np.isclose(row[0], paper.scenario.uncertainty.friction.coulomb_n) for row in drawn)


def test_variants_are_uniform_draws_of_their_seed_in_the_order_given():
    suite = read_suite(SUITES / "thesis.yaml")
    entry = next(e for e in suite.scenarios if e.variants is not None)
    rng = np.random.default_rng(entry.variants.seed)
    expected = [[rng.uniform(low, high) for low, high in entry.variants.ranges.values()] for _ in range(entry.variants.count)]
    got = [list(values.values()) for _, values in expand_variants(entry)]
    assert got == expected
    assert [name for name, _ in expand_variants(entry)] == [f"{entry.name}.v{k}" for k in range(entry.variants.count)]


def test_the_tuned_suite_runs_every_law_at_its_defaults_and_tuned_with_one_budget():
    import yaml

    tuned_files = {law: SUITES / "tuned" / f"{law}.yaml" for law in TUNED_LAWS}
    missing = [str(p) for p in tuned_files.values() if not p.is_file()]
    assert not missing, f"run the command in {SUITES / 'thesis_tuned.yaml'} to make {missing}"
    plan = load_suite_plan(SUITES / "thesis_tuned.yaml", split="test")
    labels = [a.label for a in plan.arms]
    assert labels[0] == "adaptive_off" and all(law in labels and f"{law}@tuned" in labels for law in TUNED_LAWS)
    records = {law: yaml.safe_load(path.read_text()) for law, path in tuned_files.items()}
    assert {r["trials"] for r in records.values()} == {records["sigma_mod"]["trials"]} and records["sigma_mod"]["trials"] >= 40
    assert {r["seed"] for r in records.values()} == {0} and {r["split"] for r in records.values()} == {"train"}
    for law, record in records.items():
        arm = next(a for a in plan.arms if a.label == f"{law}@tuned")
        assert record["arm"] == law and arm.settings == record["settings"]
        assert record["score"] <= record["default_score"]  # trial 0 is the defaults
    # the same test scenarios and seeds as the untuned suite
    base = load_suite_plan(SUITES / "thesis.yaml", split="test")
    assert plan.scenario_names == base.scenario_names and plan.seeds == base.seeds


def test_a_suite_may_start_from_another_with_paths_relative_to_the_base(tmp_path):
    write(tmp_path / "scen" / "mine.yaml", (REPO / "scenarios" / "paper.yaml").read_text().replace("duration: 500.0", "duration: 15.0"))
    write(tmp_path / "a" / "base.yaml", """
        name: base
        seeds: {train: [0], test: [3, 4]}
        scenarios:
          - {name: mine, scenario: ../scen/mine.yaml}
          - {name: tr, scenario: paper, split: train}
        laws: [adaptive_off, adaptive_on]
    """)
    derived = write(tmp_path / "b" / "c" / "derived.yaml", "base: ../../a/base.yaml\nname: derived\nlaws: [adaptive_off, sigma_mod]\n")
    plan = load_suite_plan(derived, split="test")
    assert plan.name == "derived" and [a.label for a in plan.arms] == ["adaptive_off", "sigma_mod"]
    assert plan.scenario_names == ("mine",) and plan.seeds == [3, 4]
    assert {r.scenario.duration for r in plan.runs} == {15.0}
    loop = write(tmp_path / "loop.yaml", "base: loop.yaml\nname: loop\n")
    with pytest.raises(MjbenchInputError, match="back to itself"):
        read_suite(loop)


@pytest.mark.parametrize("body, message", [
    ("seeds: {train: [0, 1], test: [1, 2]}\n", "must not reuse the train split's seeds"),
    ("seeds: {train: [0]}\n", "test"),
    ("scenarios:\n  - {name: p, scenario: paper, split: validation}\n", "split"),
    ("scenarios:\n  - {name: p, scenario: paper, variants: {count: 2, ranges: {uncertainty.cable.stiffness_n_per_m: [2.0, 1.0]}}}\n",
     "low <= high"),
    ("scenarios:\n  - {name: p, scenario: no_such_scenario}\n", "no built-in scenario has that name"),
])
def test_bad_suite_files_are_one_line_exit_2(tmp_path, capsys, body, message):
    text = "name: bad\nlaws: [adaptive_off]\n"
    if not body.startswith("scenarios"):
        text += "scenarios:\n  - {name: p, scenario: paper}\n"
    suite = write(tmp_path / "bad.yaml", text + body)
    out = tmp_path / "out"
    assert main(["suite", str(suite), "--out", str(out), "--dry-run"]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1 and not out.exists()


def test_suite_split_chooses_the_scenarios_and_a_missing_split_is_refused(tmp_path, capsys):
    assert main(["suite", "suites/thesis", "--split", "train", "--dry-run"]) == 0
    printed = capsys.readouterr().out
    assert "train split: 48 runs (4 scenarios x 12 laws, seeds [0]" in printed
    assert "tr_paper__adaptive_off__s0" in printed and "__s10" not in printed
    only_test = write(tmp_path / "t.yaml", "name: t\nscenarios:\n  - {name: p, scenario: paper}\nlaws: [adaptive_off]\n")
    assert main(["suite", str(only_test), "--split", "train", "--dry-run"]) == 2
    assert "has no train split" in capsys.readouterr().err


def test_the_fault_table_s_draws_decide_which_scenarios_are_seeded(tmp_path, monkeypatch):
    """A scenario runs once per seed when a fault of a kind that draws random numbers is in it
    (the table's ``draws``, mjbench/adverse/kinds.py), or the start angles are jittered; else once.
    A kind the table marks as drawing is seeded without any list elsewhere naming it."""
    import dataclasses

    from mjbench.adverse import kinds

    suite = write(tmp_path / "s.yaml", f"""
        name: s
        seeds: [1, 2, 3]
        scenarios:
          - {{name: noise, scenario: {REPO / "scenarios" / "adverse" / "sensor_noise.yaml"}}}
          - {{name: bias, scenario: {REPO / "scenarios" / "adverse" / "sensor_bias.yaml"}}}
        laws: [adaptive_off]
        """)
    plan = load_suite_plan(suite)
    assert plan.seeded == {"noise": True, "bias": False}
    assert len(plan.runs) == 3 + 1
    drawing_bias = dataclasses.replace(kinds.FAULT_KIND["sensor_bias"], draws="normal")
    monkeypatch.setitem(kinds.FAULT_KIND, "sensor_bias", drawing_bias)
    assert load_suite_plan(suite).seeded == {"noise": True, "bias": True}
