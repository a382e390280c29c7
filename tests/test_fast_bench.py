"""``mjbench bench``: the command runs end to end and writes its JSON (no timing is asserted)."""

import argparse
import json

import pytest
from fast_path import fast_path_or_skip

fast_path_or_skip("the benchmark's fast path needs a C compiler")

from mjbench.bench import format_report, register_bench_command, run_benchmarks, write_plot  # noqa: E402


def test_bench_parser_registers_with_defaults():
    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers(dest="command")
    register_bench_command(sub)
    args = parser.parse_args(["bench", "--carts", "3,6", "--sims", "none"])
    assert args.scenario == "paper" and args.carts == (3, 6) and args.sims == ()
    assert args.nsim == 64 and args.handler.__name__ == "command_bench"
    with pytest.raises(SystemExit):
        parser.parse_args(["bench", "--carts", "0"])


def test_a_tiny_benchmark_writes_every_measurement(tmp_path):
    report = run_benchmarks(
        "scenarios/paper.yaml", steps=300, reference_steps=40, repeat=1, nsim=3, nthread=2,
        carts=(3,), sims=(2,), scaling_steps=200, progress=lambda text: None,
    )
    single = report["single"]
    for name in ("raw_rollout", "raw_mj_step", "replay_rollout", "python_loop", "dm_control_env",
                 "reference_logging_off", "reference_logging_on", "fast_logging_off", "fast_logging_on",
                 "fast_runner_loop_python_recorder", "fast_consensus_logging_off", "fast_learned_logging_off"):
        assert single[name]["us_per_step"] > 0, name
        assert single[name]["ratio_to_raw"] > 0
    assert single["raw_rollout"]["ratio_to_raw"] == 1.0
    assert report["batch"]["nsim"] == 3 and report["batch"]["ratio"] > 0
    python_law = report["python_law"]  # the Python dispatcher's overhead and an example law's own cost
    for key in ("python_dispatcher_overhead", "example_python_law", "example_python_law_numpy", "learned_python_law"):
        assert {"us_per_step", "cpu_us_per_step", "repeats_us", "measured_as"} <= set(python_law[key]), key
    assert python_law["agents"] == 3 and python_law["steps"] == 40
    assert report["scaling_carts"][0]["carts"] == 3 and report["scaling_sims"][0]["nsim"] == 2
    text = format_report(report)
    assert "fast_logging_off" in text and "mujoco.batch" in text
    assert "python dispatcher overhead" in text and "example Python law" in text and "learned law" in text
    json.dumps(report)
    write_plot(report, tmp_path / "scaling.png")
    assert (tmp_path / "scaling.png").stat().st_size > 1000
