"""The Ray executor gives the same runs, ids and metrics as the local one (a local Ray, 2 CPUs)."""

import json
import shutil
from pathlib import Path

import pytest

ray = pytest.importorskip("ray")

from mjbench.sweep.plan import load_plan  # noqa: E402
from mjbench.sweep.run import run_sweep  # noqa: E402

REPO = Path(__file__).resolve().parents[1]


def short_sweep(tmp_path):
    """One point, adaptation off and on, 3 s runs, over a copy of the paper scenario."""
    root = tmp_path / "scenarios"
    root.mkdir()
    shutil.copy(REPO / "scenarios" / "paper.yaml", root / "paper.yaml")
    path = root / "tiny.yaml"
    path.write_text("base: paper.yaml\nduration: 3\noverrides: [analysis.window_start_s=1, adaptation.switch_time_s=0.5,"
                    " leader.command.start_s=0.5, uncertainty.friction.coulomb_n=1.5, uncertainty.friction.static_n=2.1]\n")
    return path


@pytest.fixture
def local_ray():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def test_ray_and_local_executors_give_identical_results(tmp_path, local_ray):
    plan = load_plan(short_sweep(tmp_path))
    local = run_sweep(plan, tmp_path / "local", executor="local", jobs=1, log=lambda line: None)
    remote = run_sweep(plan, tmp_path / "ray", executor="ray", log=lambda line: None)
    assert set(local.records) == set(remote.records) == {r.run_id for r in plan.runs}
    for run_id, record in local.records.items():
        other = remote.records[run_id]
        assert record["status"] == other["status"] == "ok"
        assert record["metrics"] == other["metrics"]  # bit-identical
        assert (record["executor"], other["executor"]) == ("local", "ray")
    ray_log = [json.loads(x) for x in (tmp_path / "ray" / "runs.jsonl").read_text().splitlines()]
    assert len(ray_log) == 2 and ray.is_initialized()  # a Ray started by the caller is left running
    again = run_sweep(plan, tmp_path / "ray", executor="ray", log=lambda line: None)
    assert again.ran == () and len(again.skipped) == 2
