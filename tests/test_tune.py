"""mjbench tune: resumable, seeded, pruned, refusing bad input; tuned.yaml read back by a suite.

Each test runs a tiny suite of 3 s runs (two train scenarios, one test scenario) so that a study
of a few trials takes seconds; docs/laws.md ("Tuning") describes the rules checked here."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

optuna = pytest.importorskip("optuna")

from mjbench.cli import main  # noqa: E402

SHORT = "{analysis.window_start_s: 1, leader.command.start_s: 0.5, adaptation.switch_time_s: 0.5}"
SHAKY = '''
from mjbench.laws import Command, Tunable
from mjbench.laws.thesis import ThesisLaw


class Shaky(ThesisLaw):
    """The thesis law without adaptation, its voltage times ``scale``: below about 0.2 the
    pendulums fall (with adaptation on, a falling pendulum would make the Python law's weight
    sub-steps, and the test, slow)."""

    name = "shaky"
    adaptive = False
    tunables = (Tunable("scale", -1.0, 1.0),)

    def __init__(self, scale: float = 1.0):
        super().__init__()
        self.scale = float(scale)
        self._settings = {"scale": self.scale}

    def step(self, inputs):
        command = super().step(inputs)
        return Command(command.voltage_v * self.scale, command.message, command.reference_m)


class Plain(ThesisLaw):
    name = "plain_untunable"
    tunables = ()
'''


@pytest.fixture(scope="module")
def shaky_plugin(tmp_path_factory) -> Path:
    """One file for the module: a plugin's laws register once per process."""
    path = tmp_path_factory.mktemp("plugin") / "shaky.py"
    path.write_text(SHAKY)
    return path


@pytest.fixture(autouse=True)
def _plugins_env_restored(monkeypatch):
    """--plugin in this process exports MJBENCH_PLUGINS; later tests must not inherit it."""
    monkeypatch.setenv("MJBENCH_PLUGINS", os.environ.get("MJBENCH_PLUGINS", ""))


def tiny_suite(folder: Path, laws=("adaptive_off", "sigma_mod"), train=True, duration: float = 3.0) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    train_entries = textwrap.dedent(f'''
          - {{name: tr_paper, scenario: paper, split: train, set: {SHORT}}}
          - name: tr_friction
            scenario: paper
            split: train
            set: {{analysis.window_start_s: 1, leader.command.start_s: 0.5, adaptation.switch_time_s: 0.5, uncertainty.friction.coulomb_n: 1.3}}
    ''') if train else ""
    path = folder / "tiny.yaml"
    path.write_text(textwrap.dedent('''
        name: tiny
        duration: DURATION
        seeds: {train: [0], test: [5]}
        initial_angle_jitter_rad: 0.002
        baseline: adaptive_off
        scenarios:
    ''').replace("DURATION", repr(float(duration))) + textwrap.indent(train_entries, "  ") + f"  - {{name: paper, scenario: paper, set: {SHORT}}}\n"
        + f"laws: [{', '.join(laws)}]\n")
    return path


def study_trials(out: Path):
    study = optuna.load_study(study_name="mjbench-tune", storage=f"sqlite:///{out / 'study.db'}")
    return study.get_trials(deepcopy=False)


def finished(trials):
    return [t for t in trials if t.state.name in ("COMPLETE", "PRUNED")]


def test_a_study_resumes_without_rerunning_and_the_seed_fixes_the_trials(tmp_path, capsys):
    suite = tiny_suite(tmp_path)
    first = tmp_path / "a"
    assert main(["tune", str(suite), "--law", "sigma_mod", "--trials", "4", "--jobs", "2", "--out", str(first)]) == 0
    assert len(finished(study_trials(first))) == 4
    runs_before = (first / "runs.jsonl").read_text().splitlines()
    assert len(runs_before) == 2 + 4 * 2  # the baseline's 2 runs, then 2 per trial
    capsys.readouterr()
    assert main(["tune", str(suite), "--law", "sigma_mod", "--trials", "6", "--jobs", "2", "--out", str(first)]) == 0
    printed = capsys.readouterr().out
    trials = study_trials(first)
    assert len(trials) == 6 and len(finished(trials)) == 6  # exactly N: nothing rerun, nothing extra
    runs_after = (first / "runs.jsonl").read_text().splitlines()
    assert runs_after[: len(runs_before)] == runs_before and len(runs_after) == len(runs_before) + 2 * 2
    assert "the baseline" not in printed  # its runs were read back
    ids = [json.loads(line)["run_id"] for line in runs_after]
    assert len(set(ids)) == len(ids)
    # trial 0 is the law's defaults
    assert trials[0].params == {"sigma": 0.05, "gamma_scale": 1.0, "reference_time_scale": 1.0}
    # the same seed in one go and with another --jobs gives the same trials; another seed does not
    same = tmp_path / "b"
    assert main(["tune", str(suite), "--law", "sigma_mod", "--trials", "4", "--jobs", "1", "--out", str(same)]) == 0
    assert [t.params for t in study_trials(same)] == [t.params for t in trials[:4]]
    assert [t.value for t in study_trials(same)] == [t.value for t in trials[:4]]
    other = tmp_path / "c"
    assert main(["tune", str(suite), "--law", "sigma_mod", "--trials", "2", "--seed", "1", "--out", str(other)]) == 0
    assert study_trials(other)[1].params != trials[1].params
    tuned = __import__("yaml").safe_load((first / "tuned.yaml").read_text())
    best = min((t for t in trials if t.state.name == "COMPLETE"), key=lambda t: t.value)
    assert tuned["law"] == "sigma_mod" and tuned["settings"] == {**best.params} and tuned["score"] == best.value
    assert tuned["trials"] == 6 and tuned["split"] == "train" and tuned["default_score"] == trials[0].value
    assert tuned["versions"]["mujoco"] and "RMS(y_i - y0)" in tuned["objective"]
    rows = list(csv.DictReader((first / "trials.csv").open()))
    assert [int(r["number"]) for r in rows] == list(range(6)) and float(rows[0]["param_sigma"]) == 0.05
    assert (first / "history.png").stat().st_size > 1000


def test_a_trial_that_cannot_win_is_pruned_and_recorded_as_pruned(tmp_path, shaky_plugin):
    suite = tiny_suite(tmp_path, laws=("adaptive_off",))
    plugin = shaky_plugin
    out = tmp_path / "t"
    assert main(["tune", str(suite), "--law", "shaky", "--plugin", str(plugin), "--trials", "3", "--batch", "1",
                 "--jobs", "1", "--out", str(out)]) == 0
    trials = study_trials(out)
    assert trials[0].state.name == "COMPLETE" and trials[0].params == {"scale": 1.0}
    # the sampler's next scales (seed 0) are below 0.2: the pendulums fall in the first run, which
    # scores the penalty 10, so the bound 10 / 2 runs exceeds trial 0's score and the trial stops
    for trial in trials[1:]:
        assert trial.params["scale"] < 0.2
        assert trial.state.name == "PRUNED" and list(trial.intermediate_values) == [0]
        assert trial.value == pytest.approx(10.0 / 2)
    records = [json.loads(line) for line in (out / "runs.jsonl").read_text().splitlines()]
    assert sum(1 for r in records if r.get("trial") in (1, 2)) == 2  # one run each, not two
    rows = list(csv.DictReader((out / "trials.csv").open()))
    assert [r["state"] for r in rows] == ["complete", "pruned", "pruned"] and rows[1]["pruned_after_runs"] == "1"


def test_a_trial_cut_by_ctrl_c_is_marked_failed_and_asked_again(tmp_path):
    # 40 s runs: a trial lasts about a second, long enough to be seen running (with 3 s runs a
    # trial ends in 0.2 s, before a poll of the study can see it)
    suite = tiny_suite(tmp_path, laws=("adaptive_off",), duration=40.0)
    out = tmp_path / "t"
    command = [sys.executable, "-m", "mjbench.cli", "tune", str(suite), "--law", "sigma_mod", "--trials", "3",
               "--batch", "1", "--jobs", "1", "--out", str(out)]
    # SIGINT at its default in the child: a shell's background job (CI) starts with it ignored,
    # and Python then installs no Ctrl-C handler, so the signal would do nothing
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path,
                               preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    for line in process.stdout:
        if line.startswith("trial 0 "):
            break
    deadline = time.monotonic() + 60
    while not any(t.state.name == "RUNNING" for t in study_trials(out)):
        assert time.monotonic() < deadline and process.poll() is None, "trial 1 was never seen running"
        time.sleep(0.02)
    process.send_signal(signal.SIGINT)  # trial 1 is running now
    rest, err = process.communicate(timeout=120)
    assert process.returncode == 130, err
    assert "interrupted" in rest + err
    trials = study_trials(out)
    assert [t.state.name for t in trials] == ["COMPLETE", "FAIL"]
    cut = trials[1].params
    done = subprocess.run(command, capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "asked again" in done.stdout
    trials = study_trials(out)
    assert len(finished(trials)) == 3
    redo = [t for t in trials if t.user_attrs.get("redo_of") == 1]
    assert len(redo) == 1 and redo[0].params == cut and redo[0].state.name in ("COMPLETE", "PRUNED")


def test_a_suite_runs_a_law_with_the_settings_of_its_tuned_yaml(tmp_path):
    out = tmp_path / "tuned"
    out.mkdir()
    settings = {"sigma": 0.3, "gamma_scale": 4.0, "reference_time_scale": 1.5}
    (out / "sigma_mod.yaml").write_text(f"law: sigma_mod\narm: sigma_mod\nsettings: {json.dumps(settings)}\nscore: 0.9\n")
    explicit = "sigma_mod:" + ":".join(f"{k}={v!r}" for k, v in settings.items())
    board_suite = tiny_suite(tmp_path / "b", laws=("adaptive_off", "sigma_mod", "sigma_mod@../tuned/sigma_mod.yaml",
                                                  explicit))
    board = tmp_path / "board"
    assert main(["suite", str(board_suite), "--out", str(board), "--no-report"]) == 0
    laws = json.loads((board / "leaderboard.json").read_text())["laws"]
    tuned = laws["sigma_mod@tuned"]
    assert tuned["law"] == "sigma_mod" and tuned["settings"] == settings
    same = [label for label in laws if label.startswith("sigma_mod_")]
    assert len(same) == 1
    assert tuned["scenarios"]["paper"]["agents"] == laws[same[0]]["scenarios"]["paper"]["agents"]
    assert tuned["scenarios"]["paper"]["agents"] != laws["sigma_mod"]["scenarios"]["paper"]["agents"]


@pytest.mark.parametrize("arguments, expected", [
    (["--law", "no_such_law"], "no law named 'no_such_law'"),
    (["--law", "plain_untunable"], "declares no tunables"),
    (["--law", "sigma_mod", "--trials", "0"], "--trials 0"),
    (["--law", "sigma_mod@x.yaml"], "tune a law by name"),
    (["--law", "sigma_mod", "--split", "nope"], None),
])
def test_bad_tune_input_is_one_line_and_writes_nothing(tmp_path, capsys, shaky_plugin, arguments, expected):
    suite = tiny_suite(tmp_path, laws=("adaptive_off",))
    plugin = shaky_plugin
    out = tmp_path / "out"
    with pytest.raises(SystemExit) if expected is None else _nothing():
        code = main(["tune", str(suite), "--plugin", str(plugin), "--out", str(out), *arguments])
        assert code == 2
        err = capsys.readouterr().err
        assert expected in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not out.exists()


def test_a_suite_without_a_train_split_and_a_tuned_yaml_of_another_law_are_refused(tmp_path, capsys):
    suite = tiny_suite(tmp_path, laws=("adaptive_off",), train=False)
    out = tmp_path / "out"
    assert main(["tune", str(suite), "--law", "sigma_mod", "--out", str(out)]) == 2
    assert "has no train split" in capsys.readouterr().err and not out.exists()
    other = tmp_path / "e_mod.yaml"
    other.write_text("law: e_mod\narm: e_mod\nsettings: {sigma: 2.0}\n")
    wrong = tiny_suite(tmp_path / "w", laws=("adaptive_off", f"sigma_mod@{other}"))
    board = tmp_path / "board"
    assert main(["suite", str(wrong), "--out", str(board)]) == 2
    err = capsys.readouterr().err
    assert "is for 'e_mod'" in err and len(err.strip().splitlines()) == 1 and not board.exists()


class _nothing:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


@pytest.mark.slow
def test_trials_on_ray_are_the_trials_of_local_workers(tmp_path):
    pytest.importorskip("ray")
    suite = tiny_suite(tmp_path)
    local, ray_out = tmp_path / "local", tmp_path / "ray"
    assert main(["tune", str(suite), "--law", "sigma_mod", "--trials", "4", "--jobs", "2", "--out", str(local)]) == 0
    assert main(["tune", str(suite), "--law", "sigma_mod", "--trials", "4", "--jobs", "2", "--executor", "ray",
                 "--out", str(ray_out)]) == 0
    a, b = study_trials(local), study_trials(ray_out)
    assert [t.params for t in a] == [t.params for t in b] and [t.value for t in a] == [t.value for t in b]
    executors = {json.loads(line).get("executor") for line in (ray_out / "runs.jsonl").read_text().splitlines()}
    assert "ray" in executors


def test_a_vectorized_law_s_trials_step_in_lockstep_with_the_scores_of_one_run_at_a_time(tmp_path):
    """Issue 22: tuning a user's numpy law (examples/laws/pd_consensus.py, vectorized) steps each
    trial's runs together in lockstep (records ``lockstep: true``), with exactly the trials'
    scores of running them one by one in the worker processes."""
    from mjbench.laws.registry import load_plugin
    from mjbench.tune.study import prepare, tune

    load_plugin(str(Path(__file__).resolve().parents[1] / "examples" / "laws" / "pd_consensus.py"))
    suite = tiny_suite(tmp_path, laws=("adaptive_off",))
    setup = prepare(suite, "pd_consensus")
    quiet = lambda line: None  # noqa: E731
    together = tune(setup, tmp_path / "lockstep", trials=3, jobs=2, log=quiet)
    alone = tune(setup, tmp_path / "alone", trials=3, jobs=2, log=quiet, lockstep=False)
    records = [json.loads(line) for line in (tmp_path / "lockstep" / "runs.jsonl").read_text().splitlines()]
    trial_records = [r for r in records if "trial" in r]
    assert len(trial_records) == 3 * 2 and all(r.get("lockstep") is True for r in trial_records)
    assert not any("lockstep" in json.loads(line) for line in (tmp_path / "alone" / "runs.jsonl").read_text().splitlines()
                   if "trial" in json.loads(line))
    a, b = study_trials(tmp_path / "lockstep"), study_trials(tmp_path / "alone")
    assert [t.params for t in a] == [t.params for t in b]
    assert [t.value for t in a] == [t.value for t in b]
    assert [t.user_attrs["run_scores"] for t in a] == [t.user_attrs["run_scores"] for t in b]
    assert together["score"] == alone["score"]
