"""Bad input and awkward situations on the newer commands (issue 25): each case runs a real
``python -m mjbench.cli`` process and checks the exit code, the one line it prints (no
traceback) and that nothing was written where the command was told to write."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
EXIT_POOR_FIT = 1  # mjbench.calibrate.cli: the fit ran, its result is poor


def _cli(*args, cwd=REPO):
    return subprocess.run([sys.executable, "-m", "mjbench.cli", *map(str, args)], cwd=cwd, capture_output=True,
                          text=True, timeout=600)


def _one_line(result, code: int, fragment: str) -> str:
    assert result.returncode == code, (result.returncode, result.stderr[-2000:])
    assert "Traceback" not in result.stderr, result.stderr
    lines = [line for line in result.stderr.strip().splitlines() if line]
    assert len(lines) == 1, result.stderr
    assert fragment in lines[0], lines[0]
    return lines[0]


@pytest.fixture(scope="module")
def short_log(tmp_path_factory):
    """A 12 s paper run (log recorded every 10 ms)."""
    out = tmp_path_factory.mktemp("short") / "run"
    done = _cli("run", "paper", "--set", "duration=12", "--out", out)
    assert done.returncode == 0, done.stderr
    return out


def _file_in_the_way(tmp_path: Path) -> Path:
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder\n")
    return blocker


@pytest.mark.parametrize("argv, target", [
    (["run", "paper", "--set", "duration=12", "--out", "{x}/run"], "{x}/run"),
    (["compare", "paper", "--set", "duration=12", "--out", "{x}/cmp"], "{x}/cmp"),
    (["excite", "paper", "--out", "{ok}/p.csv", "--simulate", "{x}/s.csv"], "{ok}/p.csv"),
    (["calibrate", "{log}/run.mcap", "--scenario", "paper", "--out", "{x}/cal"], "{x}/cal"),
    (["replay", "{log}/run.mcap", "--out", "{x}/replay"], "{x}/replay"),
    (["layout", "{log}", "--out", "{x}/layout.json"], "{x}/layout.json"),
    (["report", "{log}", "--out", "{x}/report.html"], "{x}/report.html"),
    (["suite", "suites/thesis", "--out", "{x}/suite", "--limit", "1"], "{x}/suite"),
])
def test_an_output_that_cannot_be_written_is_refused_before_any_work(argv, target, short_log, tmp_path):
    """--out (or --simulate) under a file: exit 2, 'cannot write', checked before the work (the
    excite profile, whose --out is fine, is not written either)."""
    blocker = _file_in_the_way(tmp_path)
    ok = tmp_path / "ok"
    ok.mkdir()
    values = {"x": blocker, "ok": ok, "log": short_log}
    result = _cli(*[a.format(**values) for a in argv])
    line = _one_line(result, 2, "cannot write")
    assert "is a file, not a folder" in line and "choose another --" in line
    assert not Path(target.format(**values)).exists()
    assert list(ok.iterdir()) == []


def test_an_immutable_output_folder_is_refused_even_for_root(tmp_path):
    folder = tmp_path / "ro"
    folder.mkdir()
    if subprocess.run(["chattr", "+i", str(folder)], capture_output=True).returncode != 0:
        pytest.skip("chattr +i is not available on this file system")
    try:
        result = _cli("run", "paper", "--set", "duration=12", "--out", folder / "x")
        _one_line(result, 2, f"cannot write {folder / 'x'} (--out): ")
        assert list(folder.iterdir()) == []
    finally:
        subprocess.run(["chattr", "-i", str(folder)], capture_output=True)


@pytest.mark.parametrize("noise", ["nan", "inf", "-0.001"])
def test_excite_needs_a_finite_noise_rms(noise, tmp_path):
    result = _cli("excite", "paper", "--out", tmp_path / "p.csv", "--simulate", tmp_path / "s.csv", "--noise", noise)
    _one_line(result, 2, "give a finite RMS >= 0 (m)")
    assert list(tmp_path.iterdir()) == []


def test_calibrate_fits_a_short_run_log(short_log, tmp_path):
    """A 12 s run log (records every 10 ms: 3 or 4 samples in a 40 ms window around a segment
    start) calibrates: the state at such a start is fitted to the 4 nearest samples."""
    result = _cli("calibrate", short_log / "run.mcap", "--scenario", "paper", "--out", tmp_path / "cal",
                  "--max-segments", "8", "--iterations", "3")
    assert result.returncode in (0, EXIT_POOR_FIT), result.stderr  # a poor fit: this log hardly excites agent 2
    assert "Traceback" not in result.stderr and (tmp_path / "cal" / "calibration.json").is_file()


def test_a_suite_file_may_name_a_built_in_scenario(tmp_path):
    suite = tmp_path / "suite.yaml"
    suite.write_text(textwrap.dedent("""\
        name: small
        seeds: [0]
        scenarios:
          - {name: p, scenario: paper, set: {duration: 12, analysis.window_start_s: 1}}
          - {name: cut, scenario: adverse/link_cut, set: {duration: 45, analysis.window_start_s: 1}}
        laws: [adaptive_off]
        """))
    result = _cli("suite", suite, "--out", tmp_path / "out", "--no-report", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "out" / "leaderboard.json").is_file()


def test_a_network_scenario_given_to_run_is_one_line(tmp_path):
    result = _cli("run", "network/thesis_fig37_driver5", "--out", tmp_path / "x")
    _one_line(result, 2, "a network scenario (kind: network), not a cart scenario: run it with mjbench network")
    assert not (tmp_path / "x").exists()


def test_two_laws_with_one_name_in_one_plugin_are_refused(tmp_path):
    plugin = tmp_path / "two_same.py"
    plugin.write_text(textwrap.dedent("""\
        from mjbench.laws import Command, Law

        class TwinA(Law):
            name = "twin_law"
            def step(self, inputs):
                return Command(0.0, 0.0)

        class TwinB(Law):
            name = "twin_law"
            def step(self, inputs):
                return Command(1.0, 0.0)
        """))
    result = _cli("laws", "--plugin", plugin)
    _one_line(result, 2, "classes TwinA and TwinB are both named 'twin_law'; give each law its own name")


def test_layout_reads_a_log_cut_short_like_replay_does(short_log, tmp_path):
    """A log whose writer was killed (no summary, no footer, a cut last record): layout takes its
    channels from the head of the file, as replay reads what is there."""
    cut = tmp_path / "cut"
    cut.mkdir()
    data = (short_log / "run.mcap").read_bytes()
    (cut / "run.mcap").write_bytes(data[: len(data) * 6 // 10])
    assert _cli("replay", cut / "run.mcap", "--out", tmp_path / "replayed").returncode == 0
    result = _cli("layout", cut)
    assert result.returncode == 0, result.stderr
    assert (cut / "foxglove_layout.json").is_file()


def test_calibrate_checks_its_arguments_before_it_warns_about_the_log(short_log, tmp_path):
    result = _cli("calibrate", short_log / "run.mcap", "--scenario", "paper", "--fit", "agent1.nokey", "--out", tmp_path / "c")
    _one_line(result, 2, "--fit 'agent1.nokey': not a fittable parameter")  # no sparse-record warning before it
    assert not (tmp_path / "c").exists()


@pytest.mark.parametrize("arms, message", [
    ("", "--arms: empty; give law names separated by commas"),
    ("sigma_mod:sigma=0.1:sigma=0.2", "the setting sigma is given twice"),
    ("adaptive_off,nolaw", "arm nolaw: no law named 'nolaw'"),
])
def test_bad_arms_are_one_line(arms, message, tmp_path):
    result = _cli("compare", "paper", "--set", "duration=12", "--arms", arms, "--out", tmp_path / "x")
    line = _one_line(result, 2, message)
    assert "controller.law" not in line
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("entry, laws, message", [
    ("{name: n, scenario: network/thesis_fig37_driver5}", "[adaptive_off]", "a network scenario (kind: network)"),
    ("{name: p, scenario: paper, set: {duration: 12}}", "[adaptive_off, nolaw]",
     "suite.yaml: laws: arm nolaw: no law named 'nolaw'"),  # the suite and its laws, not controller.law
])
def test_a_bad_suite_entry_is_one_line(entry, laws, message, tmp_path):
    suite = tmp_path / "suite.yaml"
    suite.write_text(f"name: s\nseeds: [0]\nscenarios:\n  - {entry}\nlaws: {laws}\n")
    result = _cli("suite", suite, "--out", tmp_path / "out", "--no-report", cwd=tmp_path)
    line = _one_line(result, 2, message)
    assert "controller.law" not in line and not (tmp_path / "out").exists()


def test_report_on_a_file_says_it_is_a_file(short_log):
    result = _cli("report", short_log / "metrics.json")
    _one_line(result, 2, "a file, not a folder; give the folder that mjbench run, compare, suite or tune wrote")


def test_parallel_env_refuses_a_negative_seed_and_actions_for_no_agent():
    import numpy as np

    from mjbench.envs.parallel import parallel_env

    for jitter in (0.0, 0.002):
        env = parallel_env("paper", initial_angle_jitter_rad=jitter, duration_s=12)
        with pytest.raises(ValueError, match=r"reset\(seed=-1\): give a whole number >= 0"):
            env.reset(seed=-1)
    env.reset(seed=0)
    actions = {name: np.zeros(env.action_space(name).shape) for name in env.agents}
    with pytest.raises(KeyError, match=r"actions for \['nobody'\], which are not live agents"):
        env.step({**actions, "nobody": np.zeros(1)})
    env.step(actions)  # the live agents' actions alone are fine


def test_a_numpy_number_in_a_scenario_error_is_shown_as_a_number():
    import numpy as np

    from mjbench.errors import MjbenchInputError
    from mjbench.scenario.loader import validate_document

    with pytest.raises(MjbenchInputError) as caught:
        validate_document({"duration": np.float64(-0.049)}, source="s.yaml")
    assert "(got -0.049)" in str(caught.value) and "np.float64" not in str(caught.value)


def test_a_comparison_cut_during_its_figures_has_no_comparison_json(tmp_path, monkeypatch):
    """comparison.json is written last: a folder that has it is complete."""
    import mjbench.io.logged as logged
    from mjbench.scenario import load_scenario

    def interrupted(out, results):
        raise KeyboardInterrupt

    monkeypatch.setattr(logged, "_comparison_figures", interrupted)
    scenario = load_scenario("paper", ["duration=12"])
    with pytest.raises(KeyboardInterrupt):
        logged.compare_logged(scenario, tmp_path / "cmp", jobs=2, progress=False, write=True)
    assert not (tmp_path / "cmp" / "comparison.json").exists()
    assert (tmp_path / "cmp" / "adaptive_on" / "metrics.json").is_file()  # the arms had finished: kept


def test_a_log_out_of_time_order_names_plain_numbers(tmp_path):
    """calibrate on a CSV whose time goes back: the two times as numbers, not np.float64(...)."""
    log = tmp_path / "lab.csv"
    rows = ["time_s,agent1.voltage_v,agent1.position_m,agent1.angle_rad"]
    rows += [f"{t:.3f},0.0,0.0,0.0" for t in [k * 0.001 for k in range(300)]]
    rows[50] = "0.049,0.0,0.0,0.0"
    rows[51] = "0.049,0.0,0.0,0.0"
    log.write_text("\n".join(rows) + "\n")
    result = _cli("calibrate", log, "--scenario", "paper", "--out", tmp_path / "c")
    line = _one_line(result, 2, "time_s does not increase at sample")
    assert "(0.049 then 0.049)" in line and "np.float64" not in line
