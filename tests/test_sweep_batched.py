"""The local executor's batched path (mjbench.sweep.batched): which runs share a batch, and
that a batched run's record equals the record of the same run in a worker process."""

import json
import shutil
from pathlib import Path

from fast_path import fast_path_or_skip

fast_path_or_skip("the batched path needs the compiled controller (a C compiler)")

from mjbench.scenario import load_scenario  # noqa: E402
from mjbench.sweep.batched import batch_groups  # noqa: E402
from mjbench.sweep.executors import RunTask  # noqa: E402
from mjbench.sweep.plan import load_plan  # noqa: E402
from mjbench.sweep.run import run_sweep  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
SHORT = ["duration=4", "analysis.window_start_s=1", "adaptation.switch_time_s=0.5", "leader.command.start_s=0.5"]
SAME = ("status", "error", "metrics", "ended", "events", "sim_time_s", "steps")


def _task(name, extra=()):
    return RunTask(name, load_scenario(REPO / "scenarios" / "paper.yaml", SHORT + list(extra)))


def test_runs_that_cannot_share_a_batch_go_to_the_worker_processes():
    tasks = [
        _task("a"), _task("b", ["uncertainty.friction.coulomb_n=1.0", "uncertainty.friction.static_n=1.4"]),
        _task("reference", ["controller.implementation=reference"]),
        _task("faults", ["faults=[{kind: actuator_bias, agent: agent1, volts: 0.5, start_s: 1}]"]),
        _task("refused", ["design.force=false",
                          "controller.agents={agent2: {K1: [-5.0, 1.0], K2: 1.0, gamma_w: [5, 5, 5]}}"]),
        _task("longer", ["duration=5"]),  # nobody to share a batch with
        _task("c", ["seed=3"]), _task("d", ["uncertainty.cable.stiffness_n_per_m=2.0"]),
        _task("e", ["safety.pendulum_limit_rad=0.1"]),
    ]
    groups, rest = batch_groups(tasks, rows=3)
    assert [[t.run_id for t in g] for g in groups] == [["a", "b", "faults"], ["c", "d", "e"]]
    assert [t.run_id for t in rest] == ["reference", "refused", "longer"]


def test_a_sweep_gives_the_same_records_batched_and_in_worker_processes(tmp_path):
    """8 runs: implementation auto (batched) and reference (processes), a pendulum limit that
    stops the run at once or never, both arms. Every record is the same either way."""
    root = tmp_path / "scenarios"
    (root / "sweeps").mkdir(parents=True)
    shutil.copy(REPO / "scenarios" / "paper.yaml", root / "paper.yaml")
    path = root / "sweeps" / "mixed.yaml"
    path.write_text(f"base: ../paper.yaml\noverrides: {json.dumps(SHORT + ['safety.on_failure=stop'])}\n"
                    "axes:\n  - {key: controller.implementation, values: [auto, reference]}\n"
                    "  - {key: safety.pendulum_limit_rad, values: [0.003, 0.35]}\n")
    plan = load_plan(path)
    batched = run_sweep(plan, tmp_path / "batched", jobs=2, run_lines=False).records
    processes = run_sweep(plan, tmp_path / "processes", jobs=2, run_lines=False, batch=False).records
    assert sorted(batched) == sorted(processes) and len(batched) == 8
    for run_id, record in batched.items():
        assert {k: record[k] for k in SAME} == {k: processes[run_id][k] for k in SAME}, run_id
        assert ("batched" in record) == (record["point"] in (0, 1)) and "batched" not in processes[run_id]
    statuses = sorted(r["status"] for r in batched.values())
    assert statuses == ["ok"] * 4 + ["stopped"] * 4  # the 0.003 rad limit stops both implementations' runs
    assert all("pendulum_limit" in r["error"] for r in batched.values() if r["status"] == "stopped")


def test_without_the_compiled_controller_every_run_goes_to_the_worker_processes(monkeypatch):
    from mjbench.fast import build

    def unavailable():
        raise build.FastPathUnavailable("no C compiler found (test)")

    monkeypatch.setattr(build, "load_kernel", unavailable)
    tasks = [_task("a"), _task("b", ["seed=2"])]
    groups, rest = batch_groups(tasks)
    assert groups == [] and [t.run_id for t in rest] == ["a", "b"]
