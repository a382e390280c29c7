"""The one stepping core (issue 22): typed protocols, one watch, the same outputs as before.

* the built-in dispatchers, record stores and the run log satisfy the protocols of
  mjbench/stepping/protocols.py, and nothing in the stepping code probes its collaborators
  with ``hasattr``/``getattr``;
* runs through each loop (the runner with the reference and the compiled controller, the
  Monte Carlo batch, the PettingZoo environment) give the metrics, events, end and recorded
  signals that mjbench gave before the core (tests/data/before_issue22.json, made at commit
  76e2118 by tests/data/before_issue22.py), bit for bit;
* the log's events are the metrics' events (one detector each);
* the environment's termination is the runner's stop rule with its own ``on_failure``.
"""

from __future__ import annotations

import ast
import importlib.util
import json
from pathlib import Path

import mujoco
import numpy as np
import pytest

from mjbench.scenario import load_scenario
from mjbench.stepping.protocols import Dispatcher, RecordStore, Sink

REPO = Path(__file__).resolve().parents[1]
BEFORE = json.loads((REPO / "tests" / "data" / "before_issue22.json").read_text())


def _generator():
    """tests/data/before_issue22.py, which made the saved outputs: the same runs, digests and cleaning here."""
    spec = importlib.util.spec_from_file_location("before_issue22", REPO / "tests" / "data" / "before_issue22.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


MADE = _generator()
RUN_SPECS, digests, clean = MADE.RUNS, MADE.digests, MADE.clean
same_mujoco = pytest.mark.skipif(mujoco.__version__ != BEFORE["mujoco_version"],
                                 reason=f"the outputs were made with MuJoCo {BEFORE['mujoco_version']}")


# --- the protocols --------------------------------------------------------------------------------

def test_the_built_in_collaborators_satisfy_the_protocols(tmp_path):
    from mjbench.io.mcap_log import McapSink
    from mjbench.stepping.core import prepare_run

    scenario = load_scenario("paper", ["duration=0.05", "analysis.window_start_s=0"])
    for implementation in ("reference", "fast"):
        s = scenario.model_copy(update={"controller": scenario.controller.model_copy(
            update={"implementation": implementation})})
        parts = prepare_run(s)
        assert isinstance(parts.dispatcher, Dispatcher), implementation
        data = parts.plant.make_data()
        parts.dispatcher.start(data)
        for full in (False, True):
            store = parts.dispatcher.record_store(50, 10, data, full=full)
            assert isinstance(store, RecordStore), (implementation, full)
    assert isinstance(McapSink(tmp_path / "x.mcap"), Sink)

    class NoEvent:  # a sink without ``event`` is not a Sink (the core calls every member)
        def start(self, context): ...
        def advance(self, store): ...
        def finish(self, status): ...

    assert not isinstance(NoEvent(), Sink)


def test_the_stepping_code_does_not_probe_its_collaborators():
    probes = []
    for path in [*sorted((REPO / "mjbench" / "stepping").glob("*.py")), REPO / "mjbench" / "runner.py"]:
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in ("hasattr", "getattr"):
                probes.append(f"{path.name}:{node.lineno}")
    assert not probes, f"hasattr/getattr in the stepping core: {probes}"


# --- the same outputs as before the core ----------------------------------------------------------

def _runs():
    for key in sorted(BEFORE["runs"]):
        yield pytest.param(key, id=key)


@same_mujoco
@pytest.mark.parametrize("key", list(_runs()))
def test_a_run_gives_what_it_gave_before_the_core(key):
    from mjbench.runner import run_scenario

    name, implementation = key.split("/")
    scenario, overrides = RUN_SPECS[name]
    result = run_scenario(load_scenario(scenario, overrides + [f"controller.implementation={implementation}"]),
                          progress=False)
    before = BEFORE["runs"][key]
    assert clean(result.metrics) == before["metrics"]
    assert digests(result.series) == before["signals"]
    assert result.steps == before["steps"]


@same_mujoco
def test_the_monte_carlo_batch_gives_what_it_gave_before_the_core():
    from mjbench.batch.montecarlo import MonteCarlo
    from mjbench.batch.variations import with_overrides

    scenario, overrides, seeds = MADE.BATCH
    base = load_scenario(scenario, overrides)
    runs = MonteCarlo([with_overrides(base, {"seed": seed}) for seed in seeds], nthread=1).run_monitored()
    assert len(runs) == len(BEFORE["batch"])
    for run, before in zip(runs, BEFORE["batch"]):
        assert clean(run.metrics) == before["metrics"]
        assert digests(run.series) == before["signals"]
        assert run.steps == before["steps"]


ENV_SPECS = {"paper": MADE.ENV}


@same_mujoco
@pytest.mark.parametrize("label", ["paper"])
def test_an_environment_episode_gives_what_it_gave_before_the_core(label):
    pytest.importorskip("pettingzoo")
    from mjbench.envs.parallel import parallel_env
    from mjbench.envs.policy import LawPolicy, run_episode

    scenario, overrides = ENV_SPECS[label]
    env = parallel_env(load_scenario(scenario, overrides), message="action")
    result = run_episode(env, LawPolicy(env, "thesis"))
    before = BEFORE["env"][label]
    assert clean(result["metrics"]) == before["metrics"]
    assert digests(env.series()) == before["signals"]
    assert result["returns"] == before["returns"]


def test_the_saved_outputs_cover_events_stops_and_every_loop():
    """What the comparisons above rest on: the saved runs include stopped and completed ends,
    contacts, pendulum falls, faults and the adaptation switch."""
    kinds = {e["kind"] for run in BEFORE["runs"].values() for e in run["metrics"]["events"]}
    assert {"adaptation_on", "fault_start", "pendulum_limit", "cart_contact"} <= kinds
    ends = {run["metrics"]["ended"]["state"] for run in BEFORE["runs"].values()}
    assert ends == {"completed", "stopped"}, ends
    assert {b["metrics"]["ended"]["state"] for b in BEFORE["batch"]} >= {"completed"}


# --- one detector per event -----------------------------------------------------------------------

def test_the_log_holds_exactly_the_runs_events(tmp_path):
    from mjbench.io.mcap_log import McapSink
    from mjbench.io.replay import read_log
    from mjbench.runner import run_scenario

    scenario = load_scenario("adverse/sensor_stuck", ["duration=90", "safety.on_failure=continue",
                                                      "adaptation.switch_time_s=5.0"])
    result = run_scenario(scenario, progress=False, sinks=(McapSink(tmp_path / "run.mcap"),))
    log = read_log(tmp_path / "run.mcap")
    logged = [(e["time_s"], e["kind"], e["agent"], e["detail"]) for e in log.events if e["kind"] != "run_end"]
    found = [(e["time_s"], e["kind"], e["agent"], e["detail"]) for e in result.metrics["events"]]
    assert sorted(logged) == sorted(found)
    kinds = [e[1] for e in found]
    assert "cart_contact" in kinds and "pendulum_limit" in kinds and kinds.count("adaptation_on") == 1


# --- the environment's stop rule ------------------------------------------------------------------

@pytest.mark.parametrize("on_failure, scenario_rule, ends", [
    ("stop", "continue", "stopped"), ("continue", "stop", "completed"),
    (None, "stop", "stopped"), (None, "continue", "completed"),
])
def test_the_environment_applies_the_stop_rule_with_its_on_failure(on_failure, scenario_rule, ends):
    pytest.importorskip("pettingzoo")
    from mjbench.envs.parallel import parallel_env

    # agent1's pendulum starts past the 20 deg limit: a failure at the first check (t = 10 ms)
    env = parallel_env("paper", duration_s=0.1, on_failure=on_failure,
                       overrides=["platform.carts.agent1.initial_angle_rad=0.4", f"safety.on_failure={scenario_rule}"])
    env.reset(seed=0)
    steps, penalised = 0, 0
    while env.agents:
        _, rewards, terminations, _, infos = env.step({a: np.zeros(1) for a in env.agents})
        steps += 1
        penalised += rewards["agent2"] <= -env.failure_penalty
    ended = next(iter(infos.values()))["ended"]
    assert ended["state"] == ends
    assert steps == (10 if ends == "stopped" else 100)
    assert penalised == 1  # charged at the failure event, whether or not it ends the episode
    with pytest.raises(ValueError, match="on_failure"):
        parallel_env("paper", on_failure="halt")
