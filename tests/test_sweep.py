"""``mjbench sweep``: the plan (stable ids, grid / random / lhs, seeds), broken sweep files, runs
recorded as they finish (failures included), resume after a deleted record, after Ctrl-C, and
the summary's intervals and thesis claims. Every simulated run here is 3 s long (~1 s)."""

import json
import math
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from fast_path import fast_path_or_skip

from mjbench.sweep.cli import main
from mjbench.sweep.plan import load_plan
from mjbench.sweep.store import RunStore, table_rows, write_tables
from mjbench.sweep.summary import interval, summarize

REPO = Path(__file__).resolve().parents[1]
FRICTION = REPO / "scenarios" / "sweeps" / "friction.yaml"
BAD = sorted((REPO / "tests" / "data" / "bad_sweeps").glob("*.yaml"))
SHORT = ["duration=3", "analysis.window_start_s=1", "adaptation.switch_time_s=0.5", "leader.command.start_s=0.5"]


def _sweep(tmp_path: Path, name: str, body: str) -> Path:
    """A sweep file in tmp/scenarios/sweeps/ over a copy of the paper scenario, with 3 s runs."""
    root = tmp_path / "scenarios"
    (root / "sweeps").mkdir(parents=True, exist_ok=True)
    if not (root / "paper.yaml").exists():
        shutil.copy(REPO / "scenarios" / "paper.yaml", root / "paper.yaml")
    path = root / "sweeps" / f"{name}.yaml"
    path.write_text(f"base: ../paper.yaml\noverrides: {json.dumps(SHORT)}\n" + body)
    return path


def _records(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / "runs.jsonl").read_text().splitlines()]


# --- the plan ----------------------------------------------------------------------------------

def test_friction_sweep_plan_covers_friction_and_cable_levels_with_both_arms(capsys, tmp_path):
    plan = load_plan(FRICTION)
    assert len(plan.runs) == 30 and plan.points == 15 and plan.axis_labels == ("friction", "cable_stiffness")
    assert [r.arm for r in plan.runs[:2]] == ["adaptive_off", "adaptive_on"]
    levels = sorted({(r.params["uncertainty.friction.coulomb_n"], r.params["uncertainty.friction.static_n"]) for r in plan.runs})
    assert [c for c, _ in levels] == [0.25, 0.5, 1.0, 1.5, 2.0]
    assert all(math.isclose(s, 1.4 * c) for c, s in levels)  # the zipped axis sets both keys
    assert sorted({r.axes["cable_stiffness"] for r in plan.runs}) == [0.0, 0.5, 2.0]
    for run in plan.runs:
        s = run.scenario
        assert s.duration == 150.0 and s.seed == 0 and s.name == "paper"
        assert s.uncertainty.friction.coulomb_n == run.params["uncertainty.friction.coulomb_n"]
        assert s.uncertainty.cable.stiffness_n_per_m == run.axes["cable_stiffness"]
        assert s.adaptation.mode == ("off" if run.arm == "adaptive_off" else "switch")
    assert len({r.run_id for r in plan.runs}) == 30
    assert [r.run_id for r in load_plan(FRICTION).runs] == [r.run_id for r in plan.runs]  # stable
    # --dry-run prints the plan and writes nothing
    out = tmp_path / "out"
    assert main([str(FRICTION), "--dry-run", "--out", str(out)]) == 0
    printed = capsys.readouterr().out.splitlines()
    assert "30 runs = 15 points x 1 repetitions x 2 arms" in printed[0] and len(printed) == 32
    assert not out.exists()


def test_random_and_latin_hypercube_plans_are_deterministic_and_inside_the_ranges(tmp_path):
    body = ("samples: 8\nseed: 3\naxes:\n"
            "  - {key: uncertainty.cable.stiffness_n_per_m, low: 0.1, high: 10.0, log: true}\n"
            "  - {key: uncertainty.friction.static_n, low: 1.4, high: 2.0}\n"
            "  - {key: platform.carts.agent1.pendulum, values: [long, medium]}\n"
            "arms: [as_is]\n")
    for method in ("random", "lhs"):
        path = _sweep(tmp_path, method, f"method: {method}\n" + body)
        plan = load_plan(path)
        assert len(plan.runs) == 8 and [r.run_id for r in load_plan(path).runs] == [r.run_id for r in plan.runs]
        stiffness = [r.params["uncertainty.cable.stiffness_n_per_m"] for r in plan.runs]
        static = [r.params["uncertainty.friction.static_n"] for r in plan.runs]
        assert all(0.1 <= k <= 10.0 for k in stiffness) and all(1.4 <= s <= 2.0 for s in static)
        assert {r.scenario.platform.carts[0].pendulum for r in plan.runs} <= {"long", "medium"}
        if method == "lhs":  # one sample in each of the 8 strata of every axis
            assert sorted(int(8 * (math.log(k / 0.1) / math.log(100.0))) for k in stiffness) == list(range(8))
            assert sorted(int(8 * (s - 1.4) / 0.6) for s in static) == list(range(8))
            kinds = [r.params["platform.carts.agent1.pendulum"] for r in plan.runs]
            assert kinds.count("long") == kinds.count("medium") == 4


def test_run_ids_follow_the_scenario_and_seeds_follow_the_repetitions(tmp_path):
    a = load_plan(_sweep(tmp_path, "a", "repetitions: 3\nseed: 5\n"))
    assert [r.seed for r in a.runs] == [5, 5, 6, 6, 7, 7] and len({r.run_id for r in a.runs}) == 6
    b = load_plan(_sweep(tmp_path, "b", "repetitions: 3\nseed: 5\ndescription: another file, same runs\n"))
    assert [r.run_id for r in b.runs] == [r.run_id for r in a.runs]
    c = load_plan(_sweep(tmp_path, "c", "seeds: [5, 9]\nduration: 4\n"))
    assert [r.seed for r in c.runs] == [5, 5, 9, 9] and c.runs[0].scenario.duration == 4.0
    assert c.runs[0].run_id != a.runs[0].run_id  # a different duration is a different run


# --- bad input -----------------------------------------------------------------------------------

def _expected(path: Path) -> str:
    first = path.read_text().splitlines()[0] if path.read_text() else ""
    assert first.startswith("# expect: "), f"{path.name} must start with '# expect: <message fragment>'"
    return first[len("# expect: "):]


@pytest.mark.parametrize("path", BAD, ids=[p.stem for p in BAD])
def test_broken_sweep_is_refused_in_one_line(path, tmp_path, capsys):
    out = tmp_path / "out"
    code = main([str(path), "--out", str(out)])
    captured = capsys.readouterr()
    assert code == 2, captured
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert _expected(path) in lines[0], lines[0]
    assert str(path) in lines[0], "the message must name the file"
    assert captured.out == "" and list(tmp_path.iterdir()) == []


def test_no_traceback_and_nothing_run_from_a_real_process(tmp_path):
    path = REPO / "tests" / "data" / "bad_sweeps" / "python_object.yaml"
    result = subprocess.run([sys.executable, "-m", "mjbench.sweep", str(path), "--out", str(tmp_path / "x")],
                            capture_output=True, text=True, cwd=tmp_path)
    assert result.returncode == 2 and "Traceback" not in result.stderr and len(result.stderr.splitlines()) == 1
    assert "pwned" not in result.stdout and list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("options, message", [
    (["--address", "auto"], "needs --executor ray"),
    (["--jobs", "0"], "--jobs 0"),
    (["--limit", "0"], "--limit 0"),
])
def test_bad_options_are_refused(options, message, tmp_path, capsys):
    assert main([str(FRICTION), "--out", str(tmp_path / "o"), *options]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1 and not (tmp_path / "o").exists()


def test_out_that_is_a_file_is_refused(tmp_path, capsys):
    (tmp_path / "file").write_text("x")
    assert main([str(FRICTION), "--out", str(tmp_path / "file")]) == 2
    assert "is not a folder" in capsys.readouterr().err


# --- running -------------------------------------------------------------------------------------

BAD_GAINS = {"agent2": {"K1": [-5.0, -1.0], "K2": 1.0, "gamma_w": [1.0, 1.0, 1.0]}}


def test_failing_runs_are_recorded_and_the_sweep_goes_on(tmp_path, capsys):
    # point 0 runs; point 1 is refused by the design checks (A_f not Hurwitz); point 2 is stopped
    # by the pendulum-angle monitor
    body = ("arms: [as_is]\noverrides: " + json.dumps(SHORT[:1] + ["analysis.window_start_s=0.2", "safety.on_failure=stop"])
            + "\naxes:\n  - name: case\n    keys:\n"
            + f"      controller.agents: [{{}}, {json.dumps(BAD_GAINS)}, {{}}]\n"
            + "      safety.pendulum_limit_rad: [0.35, 0.35, 0.002]\n")
    path = _sweep(tmp_path, "failing", "")
    path.write_text("base: ../paper.yaml\n" + body)
    out = tmp_path / "out"
    assert main([str(path), "--out", str(out), "--jobs", "1"]) == 1  # went through, with a failed run
    captured = capsys.readouterr()
    assert "failed or were lost" in captured.err
    by_point = {r["point"]: r for r in _records(out)}
    assert [by_point[p]["status"] for p in range(3)] == ["ok", "failed", "stopped"]
    assert "fails its design checks" in by_point[1]["error"] and "metrics" not in by_point[1]
    assert "pendulum_limit" in by_point[2]["error"] and by_point[2]["sim_time_s"] < 3.0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["runs"] == {"planned": 3, "recorded": 3, "ok": 1, "failed": 1, "stopped": 1}
    # a rerun skips all three; --retry-failed reruns only the refused one
    assert main([str(path), "--out", str(out), "--jobs", "1"]) == 1
    assert "[1/" not in capsys.readouterr().out
    assert main([str(path), "--out", str(out), "--jobs", "1", "--retry-failed"]) == 1
    assert capsys.readouterr().out.count("] run ") == 1 and len(_records(out)) == 4


@pytest.mark.parametrize("path_taken", ["processes", "batch"])
def test_interrupt_and_resume_lose_and_redo_nothing(tmp_path, capsys, path_taken):
    """Ctrl-C once the first run is recorded. Worker processes: each run is recorded as it
    finishes. Batched (24 runs of 12 s, 8 to a batch with 2 jobs): a whole batch is recorded
    at once, the Ctrl-C waiting until it is."""
    # runs long enough that the sweep cannot end between the first record and the Ctrl-C (they
    # got fast), and in the batched case a third batch that starts only after the first two;
    # 40 s batched runs: with 12 s ones a fresh, idle machine once finished all three batches
    # before the Ctrl-C arrived
    if path_taken == "processes":
        values, extra, runs = "[0.0, 0.5, 1.0, 2.0]", ["--no-batch"], 8
    else:
        fast_path_or_skip("the batched sweep needs the compiled controller (without it the runs go to worker processes)")
        values, extra, runs = "[" + ", ".join(str(0.25 * k) for k in range(12)) + "]", [], 24
    path = _sweep(tmp_path, "eight", f"axes:\n  - {{key: uncertainty.cable.stiffness_n_per_m, values: {values}}}\n")
    path.write_text(path.read_text().replace('"duration=3"', '"duration=40"' if path_taken == "batch" else '"duration=10"'))
    out = tmp_path / "out"
    def default_sigint():  # a shell's background job inherits SIGINT ignored; Ctrl-C in a terminal is not
        signal.signal(signal.SIGINT, signal.SIG_DFL)

    process = subprocess.Popen([sys.executable, "-m", "mjbench.sweep", str(path), "--out", str(out), "--jobs", "2", *extra],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=default_sigint)
    log = out / "runs.jsonl"
    deadline = time.monotonic() + 60
    while not (log.exists() and log.stat().st_size > 0) and time.monotonic() < deadline and process.poll() is None:
        time.sleep(0.05)
    process.send_signal(signal.SIGINT)  # Ctrl-C once the first run is recorded
    stdout, stderr = process.communicate(timeout=60)
    assert process.returncode == 130, stderr
    assert "Traceback" not in stderr and "run the same command again to resume" in stderr
    before = log.read_text().splitlines()
    assert 1 <= len(before) < runs and all(json.loads(line)["status"] == "ok" for line in before)
    if path_taken == "batch":  # whole batches of 8: the first one, or the first two (they run side by side)
        assert len(before) in (8, 16) and {json.loads(line)["batched"] for line in before} == {8}
    assert (out / "runs.csv").read_text().count("\n") == len(before) + 1  # the tables cover what is recorded

    # resume: only the runs not recorded run, and the recorded lines stay as they were
    assert main([str(path), "--out", str(out), *extra]) == 0
    printed = capsys.readouterr().out
    assert f"skipped {len(before)} already recorded" in printed and printed.count("] run ") == runs - len(before)
    after = log.read_text().splitlines()
    assert after[: len(before)] == before and len({json.loads(x)["run_id"] for x in after}) == runs
    if path_taken == "batch":
        return

    # delete one record: exactly that run runs again
    lost = json.loads(after[3])
    log.write_text("\n".join(after[:3] + after[4:]) + "\n")
    assert main([str(path), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert printed.count("] run ") == 1 and f"run {lost['run_id']} ok" in printed
    final = _records(out)
    assert len(final) == 8 and final[-1]["run_id"] == lost["run_id"] and final[-1]["metrics"] == lost["metrics"]
    rows = (out / "runs.csv").read_text().splitlines()
    assert len(rows) == 9 and rows[0].startswith("run_id,index,point,repetition,seed,arm,status")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["runs"]["ok"] == 8 and (out / "ratio.png").stat().st_size > 1000
    ratio = summary["points"][2]["ratio_on_off"]["agent3"]["rms_reference_error_m"]
    assert ratio["n"] == 1 and 0.0 < ratio["mean"] < 1.0  # adaptation helps agent 3 even over 3 s
    assert set(summary["by_axis"]) == {"uncertainty.cable.stiffness_n_per_m"}


def test_ctrl_c_held_back_during_an_append_still_reaches_the_tables(tmp_path, monkeypatch):
    """A SIGINT that arrives while a record is written is delivered right after the append,
    before the sweep's bookkeeping sees that run: the tables must still cover it (they are
    built from the log on disk). Here the interrupt is raised at exactly that point."""
    from mjbench.sweep.run import run_sweep

    path = _sweep(tmp_path, "held", "axes:\n  - {key: uncertainty.cable.stiffness_n_per_m, values: [0.0, 1.0]}\n")
    original = RunStore.append

    def append_then_interrupt(self, record):
        original(self, record)
        raise KeyboardInterrupt  # the held-back Ctrl-C, delivered when the mask is lifted

    monkeypatch.setattr(RunStore, "append", append_then_interrupt)
    out = tmp_path / "out"
    with pytest.raises(KeyboardInterrupt):
        run_sweep(load_plan(path), out, jobs=1, run_lines=False)
    assert len(_records(out)) == 1
    rows = (out / "runs.csv").read_text().splitlines()
    assert len(rows) == 2 and rows[1].startswith(_records(out)[0]["run_id"])


def test_a_line_cut_short_is_dropped_and_the_log_stays_appendable(tmp_path):
    store = RunStore(tmp_path)
    store.append({"run_id": "a", "status": "ok"})
    with open(store.path, "ab") as stream:
        stream.write(b'{"run_id": "b", "sta')  # the process died mid-write
    assert set(store.read()) == {"a"} and "incomplete" in store.warnings[0]
    store.open()
    store.append({"run_id": "c", "status": "failed", "error": "x"})
    store.close()
    assert [json.loads(x)["run_id"] for x in store.path.read_text().splitlines()] == ["a", "c"]
    assert store.read()["c"]["status"] == "failed" and store.warnings == []


# --- the summary ---------------------------------------------------------------------------------

def test_interval_is_the_student_t_95_percent_interval():
    from scipy import stats

    values = [1.0, 2.0, 4.0]
    expected = stats.t.interval(0.95, 2, loc=sum(values) / 3, scale=stats.sem(values))
    result = interval(values)
    assert result["n"] == 3 and result["ci95"] == pytest.approx(list(expected), rel=1e-12)
    assert interval([2.0]) == {"n": 1, "mean": 2.0, "std": None, "ci95": None}
    assert interval([None])["n"] == 0


def _fake_records(plan, on_factor):
    records = {}
    for run in plan.runs:
        off = {"agent1": 0.01, "agent2": 0.001, "agent3": 0.02}
        agents = {}
        for agent, rms in off.items():
            factor = on_factor[agent] if run.arm == "adaptive_on" else 1.0
            agents[agent] = {"rms_tracking_error_m": 0.03, "rms_reference_error_m": rms * factor,
                             "rms_pendulum_angle_rad": None if agent == "agent2" else 0.003 * factor,
                             "max_abs_voltage_v": 5.0,
                             "max_weight_norm": 2.0 if run.arm == "adaptive_on" and agent != "agent2" else 0.0}
        records[run.run_id] = {**run.describe(), "status": "ok", "error": "", "metrics": {"window_s": [10, 150], "agents": agents}}
    return records


def test_summary_ratios_claims_and_tables_on_known_records(tmp_path):
    plan = load_plan(FRICTION)
    records = _fake_records(plan, {"agent1": 0.8, "agent2": 1.0, "agent3": 0.4})
    summary = summarize(plan, records)
    assert summary["runs"] == {"planned": 30, "recorded": 30, "ok": 30} and len(summary["points"]) == 15
    point = summary["points"][0]
    assert point["ratio_on_off"]["agent3"]["rms_reference_error_m"]["mean"] == pytest.approx(0.4)
    assert point["arms"]["adaptive_off"]["agent1"]["rms_reference_error_m"]["mean"] == 0.01
    assert point["claims"] == {"agent1_improves": True, "agent3_improves_most": True, "agent2_unchanged": True,
                               "weights_reach_w_max": True, "all": True}
    assert summary["claims_hold_at"] == "15 of 15 points"
    assert [v["value"] for v in summary["by_axis"]["friction"]] == [0.25, 0.5, 1.0, 1.5, 2.0]
    assert summary["by_axis"]["friction"][0]["ratio_on_off"]["agent1"]["rms_reference_error_m"]["n"] == 3
    bad = summarize(plan, _fake_records(plan, {"agent1": 0.3, "agent2": 1.2, "agent3": 0.4}))
    assert bad["points"][0]["claims"]["agent3_improves_most"] is False and bad["points"][0]["claims"]["agent2_unchanged"] is False
    written = write_tables(tmp_path, plan, records)
    assert len(table_rows(plan, records)) == 30
    assert (tmp_path / "runs.csv").read_text().splitlines()[1].split(",")[:6] == [plan.runs[0].run_id, "0", "0", "0", "0", "adaptive_off"]
    # pyarrow is in the [test] extra: runs.parquet must be written, and hold the same rows as runs.csv
    pq = pytest.importorskip("pyarrow.parquet", reason="pyarrow is in the [test] extra")
    assert sorted(p.name for p in written) == ["runs.csv", "runs.parquet"]
    table = pq.read_table(tmp_path / "runs.parquet")
    assert table.num_rows == 30 and str(table.schema.field("agent2.rms_pendulum_angle_rad").type) == "double"
    assert table.column("agent2.rms_pendulum_angle_rad").null_count == 30  # a bare cart: null in every row
    assert table.column("run_id").to_pylist() == [run.run_id for run in plan.runs]
    assert table.column("agent3.rms_reference_error_m").to_pylist()[:2] == [0.02, pytest.approx(0.02 * 0.4)]


@pytest.mark.parametrize("path", sorted((REPO / "scenarios" / "sweeps").glob("*.yaml")), ids=lambda p: p.stem)
def test_every_shipped_sweep_plans_both_arms_at_every_point(path):
    plan = load_plan(path)
    assert plan.points >= 2 and len(plan.runs) == plan.points * 2 * len(plan.sweep.seed_list)
    assert len({r.run_id for r in plan.runs}) == len(plan.runs)
    for run in plan.runs:  # every axis value reached the run's scenario
        for key, value in run.params.items():
            node = run.scenario
            for part in key.split("."):
                node = node[int(part)] if part.isdigit() else getattr(node, part)
            assert node == value, (key, value)
