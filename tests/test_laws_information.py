"""Every built-in distributed law sees only what a distributed agent may see.

The spy law (tests/test_laws_runs.py) checks what the dispatcher hands a law. These tests check
each built-in law itself, so that a new one is covered the day it is registered:

* nothing reachable from a set-up law instance is MuJoCo's model or data, the scenario, or
  another agent's law;
* the true plant does not enter: the same law built on scenarios whose true friction and cable
  differ (the nominal model being the same) sets up to the same numbers and,
  fed the same readings and messages, gives the same commands, bit for bit;
* a law's command depends on another agent only through the messages it is handed: the same
  inputs give the same commands whatever the other agents' laws were fed.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from mjbench.laws.api import Inputs
from mjbench.laws.build import make_laws
from mjbench.laws.registry import _builtins
from mjbench.scenario import load_scenario
from mjbench.scenario.schema import Scenario

PAPER = Path(__file__).resolve().parents[1] / "scenarios" / "paper.yaml"
LOCAL_LAWS = sorted(name for name, cls in _builtins().items() if getattr(cls, "information", "local") == "local")
ADAPTIVE_ON = ["adaptation.mode=on", "adaptation.switch_time_s=0.0"]
OTHER_TRUE_PLANT = ["uncertainty.friction.coulomb_n=3.0", "uncertainty.friction.static_n=4.0",
                    "uncertainty.cable.stiffness_n_per_m=2.0", "uncertainty.cable.damping_n_s_per_m=1.0"]


def _law_overrides(name):
    return [f"controller.law={name}", *ADAPTIVE_ON]


def _reachable(obj, depth=0, seen=None):
    seen = set() if seen is None else seen
    if id(obj) in seen or depth > 8:
        return []
    seen.add(id(obj))
    found = [obj]
    if isinstance(obj, dict):
        children = list(obj.values()) + list(obj.keys())
    elif isinstance(obj, (list, tuple, set, frozenset)):
        children = list(obj)
    elif hasattr(obj, "__dict__") and not isinstance(obj, type):
        children = list(vars(obj).values())
    else:
        children = []
    for child in children:
        found += _reachable(child, depth + 1, seen)
    return found


def _synthetic_inputs(law, tick, rng):
    """Readings of the agent's own state size, messages for its in-neighbours, y0 if linked."""
    ctx = law.context
    n = len(ctx.state_names)
    measurement = rng.normal(0.0, 0.02, n)
    measurement.setflags(write=False)
    messages = tuple(float(v) for v in rng.normal(0.0, 0.05, len(ctx.in_neighbours)))
    leader = 0.1 if ctx.hears_leader else None
    return Inputs(time_s=tick * ctx.period_s, measurement=measurement, neighbour_messages=messages,
                  leader_message=leader)


def _commands(laws, ticks=400, seed=3):
    rng = np.random.default_rng(seed)
    out = {}
    for name, law in laws.items():
        out[name] = []
        for tick in range(ticks):
            command = law.step(_synthetic_inputs(law, tick, rng))
            out[name].append((float(command.voltage_v), float(command.message)))
    return out


def test_every_new_law_is_among_the_checked_ones():
    for name in ("lqi", "dob", "super_twisting", "l1_adaptive", "learned", "consensus", "thesis"):
        if name in _builtins():
            assert name in LOCAL_LAWS


@pytest.mark.parametrize("name", LOCAL_LAWS)
def test_a_set_up_law_holds_no_simulator_no_scenario_and_no_other_agent(name):
    scenario = load_scenario(PAPER, _law_overrides(name))
    laws = make_laws(scenario)
    others = {id(law) for law in laws.values()}
    for agent, law in laws.items():
        _commands({agent: law}, ticks=20)
        for obj in _reachable(law):
            assert not isinstance(obj, (mujoco.MjModel, mujoco.MjData, Scenario)), (name, agent, type(obj))
            assert id(obj) == id(law) or id(obj) not in others, f"{name}/{agent} holds another agent's law"


@pytest.mark.parametrize("name", LOCAL_LAWS)
def test_the_true_plant_does_not_enter_the_law(name):
    nominal = load_scenario(PAPER, _law_overrides(name))
    other = load_scenario(PAPER, _law_overrides(name) + OTHER_TRUE_PLANT)
    assert other.uncertainty.friction.coulomb_n != nominal.uncertainty.friction.coulomb_n
    a, b = _commands(make_laws(nominal)), _commands(make_laws(other))
    assert a == b
    # and the law does react to its readings (the comparison is not between two constants)
    assert any(len({v for v, _ in series}) > 10 for series in a.values()), name


@pytest.mark.parametrize("name", LOCAL_LAWS)
def test_an_agent_s_commands_depend_on_the_others_only_through_its_inputs(name):
    scenario = load_scenario(PAPER, _law_overrides(name))
    alone = make_laws(scenario)
    together = make_laws(scenario)
    first = next(iter(alone))
    expected = _commands({first: alone[first]}, seed=5)[first]
    # the other agents' laws in the same process are fed different readings first
    _commands({k: v for k, v in together.items() if k != first}, seed=11)
    assert _commands({first: together[first]}, seed=5)[first] == expected
