"""The one signal rule (mjbench/workers.py), with real signals to real processes.

Ctrl-C is sent as a terminal sends it, to the whole process group (workers included: they must
ignore it); SIGTERM to the main process only. Either way: exit 130, one line on stderr, no
worker process left, no half-written file, and a resumed sweep or suite does not redo a run
that was recorded. The comparisons' runs are 600 s of simulated time (20 s of wall time or
more), stopped within their first second and not waited for; the sweep's and the suite's six runs are 20 s each
and are stopped right after the first is recorded; so each case takes a few seconds.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import psutil
import pytest

REPO = Path(__file__).resolve().parents[1]
PAPER = REPO / "scenarios" / "paper.yaml"
LONG = ["duration=600", "analysis.window_start_s=1"]  # 20 s of wall time or more a run
AT_ONCE_S = 8.0  # the main process ends this soon after the signal: the runs are not waited for
SIGNALS = [pytest.param("SIGINT", id="ctrl-c-to-the-group"), pytest.param("SIGTERM", id="sigterm-to-the-main")]


def _env() -> dict:
    return {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])}


def _start(argv: list[str], cwd: Path) -> subprocess.Popen:
    # its own process group (a Ctrl-C must not reach pytest); SIGINT at its default (a shell's
    # background job starts with it ignored, and Python then installs no Ctrl-C handler)
    return subprocess.Popen(argv, cwd=cwd, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def _wait_until(process: subprocess.Popen, ready, what: str, timeout_s: float = 90.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not ready():
        if process.poll() is not None:
            raise AssertionError(f"ended before {what}: {process.communicate()}")
        if time.monotonic() > deadline:
            process.kill()
            raise AssertionError(f"no {what} after {timeout_s} s")
        time.sleep(0.05)


def _workers(process: subprocess.Popen) -> list:
    """The worker processes below the main one (forked from it, or from a fork server: not the
    server itself, not multiprocessing's resource tracker)."""
    below = psutil.Process(process.pid).children(recursive=True)
    helpers = ("forkserver", "resource_tracker")
    return [p for p in below if not any(h in " ".join(p.cmdline()) for h in helpers)]


def _workers_running(process: subprocess.Popen, n: int):
    """True once ``n`` worker processes run."""
    def ready() -> bool:
        try:
            return len(_workers(process)) >= n
        except psutil.Error:
            return False
    return ready


def _interrupt(process: subprocess.Popen, signame: str) -> tuple[str, str, list[psutil.Process]]:
    """Send the signal; return stdout, stderr and the processes that were below the main one."""
    below = psutil.Process(process.pid).children(recursive=True)
    assert below, "no worker process was running"
    sent = time.monotonic()
    if signame == "SIGINT":
        os.killpg(process.pid, signal.SIGINT)
    else:
        process.send_signal(signal.SIGTERM)
    stdout, stderr = process.communicate(timeout=60)
    _interrupt.took_s = time.monotonic() - sent
    return stdout, stderr, below


def _assert_the_rule(process, stderr: str, below: list[psutil.Process], folder: Path, first: str) -> None:
    assert process.returncode == 130, stderr
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith(first), stderr
    deadline = time.monotonic() + 10
    left = below
    while left and time.monotonic() < deadline:
        left = [p for p in left if _alive(p)]
        time.sleep(0.05)
    assert not left, f"processes left running: {[(p.pid, p.cmdline()) for p in left]}"
    assert not [p for p in folder.rglob("*.tmp")], "a half-written file stayed"


def _alive(process: psutil.Process) -> bool:
    try:
        return process.is_running() and process.status() != psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return False


def _mcap_files(folder: Path) -> list[Path]:
    return sorted(folder.rglob("*.mcap"))


@pytest.mark.parametrize("signame", SIGNALS)
@pytest.mark.parametrize("with_out", [True, False], ids=["--out", "default-folder"])
def test_compare_stops_both_arms_and_keeps_no_unfinished_log(tmp_path, signame, with_out):
    out = tmp_path / "cmp" if with_out else tmp_path / "runs" / "paper"
    argv = [sys.executable, "-m", "mjbench.cli", "compare", str(PAPER), "--no-report"]
    argv += [a for key in LONG for a in ("--set", key)] + (["--out", str(out)] if with_out else [])
    process = _start(argv, tmp_path)
    _wait_until(process, lambda: len(_mcap_files(out)) == 2, "log of both arms")
    stdout, stderr, below = _interrupt(process, signame)
    _assert_the_rule(process, stderr, below, tmp_path, "mjbench compare: interrupted")
    assert _interrupt.took_s < AT_ONCE_S, f"the arms were waited for: {_interrupt.took_s:.1f} s"
    assert "did not finish and left no files" in stderr
    assert _mcap_files(tmp_path) == [], "the log of an arm that did not finish stayed"


API_SCRIPT = """
import sys
from mjbench.laws import compare

if __name__ == "__main__":  # the workers start from a fork server, which imports this file
    try:
        compare({paper!r}, overrides={overrides!r}, out={out!r}, figures=False)
    except KeyboardInterrupt as error:
        print(f"interrupted ({{type(error).__name__}}): {{error}}", file=sys.stderr)
        sys.exit(130)
    print("finished")
"""


@pytest.mark.parametrize("signame", SIGNALS)
@pytest.mark.parametrize("with_out", [True, False], ids=["out", "no-out"])
def test_the_python_compare_raises_keyboard_interrupt_the_same_with_and_without_out(tmp_path, signame, with_out):
    out = str(tmp_path / "cmp") if with_out else None
    script = tmp_path / "script.py"
    script.write_text(API_SCRIPT.format(paper=str(PAPER), overrides=LONG, out=out))
    process = _start([sys.executable, str(script)], tmp_path)
    if with_out:
        _wait_until(process, lambda: len(_mcap_files(tmp_path)) == 2, "log of both arms")
    else:
        _wait_until(process, _workers_running(process, 2), "two worker processes")
        time.sleep(1.0)  # into the runs
    stdout, stderr, below = _interrupt(process, signame)
    _assert_the_rule(process, stderr, below, tmp_path, "interrupted (KeyboardInterrupt)")
    assert _interrupt.took_s < AT_ONCE_S, f"the runs were waited for: {_interrupt.took_s:.1f} s"
    assert "finished" not in stdout and _mcap_files(tmp_path) == []
    assert [p.name for p in tmp_path.rglob("*") if p.is_file()] == ["script.py"]


def _records(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines()]  # every line whole


def _interrupt_after_the_first_record(argv: list[str], out: Path, signame: str, first: str) -> list[dict]:
    process = _start(argv, out.parent)
    log = out / "runs.jsonl"
    _wait_until(process, lambda: log.is_file() and log.stat().st_size > 0, "recorded run")
    stdout, stderr, below = _interrupt(process, signame)
    _assert_the_rule(process, stderr, below, out.parent, first)
    assert "runs are recorded in" in stderr and "run the same command again to resume" in stderr
    return _records(log)


def _cli(*args, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "mjbench.cli", *map(str, args)], cwd=cwd, env=_env(),
                          capture_output=True, text=True, timeout=600)


def _sweep(tmp_path: Path, *, duration_s: float) -> Path:
    """Three paper runs of ``duration_s`` (s), one per cable stiffness."""
    shutil.copy(PAPER, tmp_path / "paper.yaml")
    sweep = tmp_path / "sweep.yaml"
    sweep.write_text(textwrap.dedent(f"""\
        name: six
        base: paper.yaml
        overrides: ["duration={duration_s:g}", "analysis.window_start_s=1"]
        axes:
          - {{key: uncertainty.cable.stiffness_n_per_m, values: [0.0, 0.5, 1.0]}}
        """))
    return sweep


@pytest.mark.parametrize("signame", SIGNALS)
def test_an_interrupted_sweep_resumes_without_redoing_a_recorded_run(tmp_path, signame):
    sweep = _sweep(tmp_path, duration_s=20)
    out = tmp_path / "out"
    argv = [sys.executable, "-m", "mjbench.cli", "sweep", str(sweep), "--out", str(out), "--jobs", "2", "--no-batch"]
    before = _interrupt_after_the_first_record(argv, out, signame, "mjbench sweep: interrupted; ")
    assert 1 <= len(before) < 6 and all(r["status"] == "ok" for r in before)
    assert (out / "runs.csv").read_text().count("\n") == len(before) + 1  # the tables of what is recorded
    done = _cli("sweep", sweep, "--out", out, "--jobs", "1", "--limit", "1", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    after = _records(out / "runs.jsonl")
    assert after[: len(before)] == before and len(after) == len(before) + 1
    assert after[-1]["run_id"] not in {r["run_id"] for r in before}


def _suite(tmp_path: Path) -> Path:
    suite = tmp_path / "suite.yaml"
    suite.write_text(textwrap.dedent(f"""\
        name: small
        seeds: [0, 1, 2]
        initial_angle_jitter_rad: 0.002
        baseline: adaptive_off
        scenarios:
          - {{name: paper, scenario: {PAPER}, set: {{duration: 20, analysis.window_start_s: 1}}}}
        laws: [adaptive_off, adaptive_on]
        """))
    return suite


@pytest.mark.parametrize("signame", SIGNALS)
def test_an_interrupted_suite_resumes_without_redoing_a_recorded_run(tmp_path, signame):
    suite = _suite(tmp_path)
    out = tmp_path / "out"
    argv = [sys.executable, "-m", "mjbench.cli", "suite", str(suite), "--out", str(out), "--jobs", "2", "--no-report"]
    before = _interrupt_after_the_first_record(argv, out, signame, "mjbench suite: interrupted; ")
    assert 1 <= len(before) < 6
    assert (out / "leaderboard.json").is_file()  # the leaderboard of what is recorded
    done = _cli("suite", suite, "--out", out, "--jobs", "1", "--limit", "1", "--no-report", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    after = _records(out / "runs.jsonl")
    assert after[: len(before)] == before and len(after) == len(before) + 1
    assert after[-1]["run_id"] not in {r["run_id"] for r in before}


def test_a_worker_killed_mid_sweep_loses_only_its_runs_and_a_resume_reruns_those(tmp_path):
    """Workers die on SIGTERM (the runner holds it to the end of a chunk of steps): the runs in
    flight with it are recorded ``lost``, the others run on fresh workers, exit 1; a resume reruns
    only the lost ones."""
    sweep = _sweep(tmp_path, duration_s=300)  # a run takes about 2 s here: the SIGTERM lands in the first ones
    out = tmp_path / "out"
    process = _start([sys.executable, "-m", "mjbench.cli", "sweep", str(sweep), "--out", str(out), "--jobs", "2",
                      "--no-batch"], tmp_path)
    _wait_until(process, _workers_running(process, 2), "two worker processes")
    time.sleep(1.0)  # into the first runs
    worker = _workers(process)[0]
    worker.send_signal(signal.SIGTERM)
    _wait_until(process, lambda: not _alive(worker), "end of the worker that got SIGTERM", timeout_s=10)
    stdout, stderr = process.communicate(timeout=300)
    assert process.returncode == 1, stderr  # the sweep went through, with lost runs
    records = _records(out / "runs.jsonl")
    statuses = [r["status"] for r in records]
    assert len(records) == 6 and 1 <= statuses.count("lost") <= 2 and statuses.count("ok") == 6 - statuses.count("lost")
    assert statuses[-1] == "ok"  # runs after the loss went to fresh workers
    lost = {r["run_id"] for r in records if r["status"] == "lost"}
    done = _cli("sweep", sweep, "--out", out, "--jobs", "1", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    again = _records(out / "runs.jsonl")[6:]
    assert {r["run_id"] for r in again} == lost and {r["status"] for r in again} == {"ok"}
