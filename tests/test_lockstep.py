"""Vectorized laws: alone (R = 1 through the reference dispatcher) and in lockstep (R runs, the
kernel's L_EXTERNAL phases around one call of the law per agent per tick), against each run
alone, bit for bit; what the law is handed; the refusals."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mjbench.laws import Command, Law, LawError, LogField
from mjbench.laws.registry import get_law, load_plugin
from mjbench.runner import run_scenario
from mjbench.scenario import load_scenario

REPO = Path(__file__).resolve().parents[1]
PAPER = REPO / "scenarios" / "paper.yaml"
EXAMPLE = REPO / "examples" / "laws" / "pd_consensus.py"
SHORT = ["duration=3", "analysis.window_start_s=1", "leader.command.start_s=0.5", "leader.command.half_period_s=1"]
SIGNALS = ("time_s", "output_m", "reference_output_m", "leader_output_m", "command_m", "angle_rad", "voltage_v",
           "weight_norm", "adaptation_on")


def paper(*overrides):
    return load_scenario(PAPER, SHORT + list(overrides))


def example_law():
    load_plugin(EXAMPLE)
    return get_law("pd_consensus")


class PlainPD(Law):
    """examples/laws/pd_consensus.py as it was before the fast form: the per-agent API, Python floats."""

    name = "pd_plain"
    fields = (LogField("r_m", "m"), LogField("z", "m s"))

    def __init__(self, integral_gain: float = 0.0):
        self.integral_gain = float(integral_gain)

    def setup(self, context):
        self.context = context
        self.k = [float(v) for v in context.K1[0]]
        self.c = [float(v) for v in context.C[0]]
        self.weights = list(context.in_weights)
        self.total = sum(self.weights) + context.leader_gain
        self.dt = context.period_s
        self.r = 0.0
        self.z = 0.0

    def step(self, inputs):
        acc = sum(a * m for a, m in zip(self.weights, inputs.neighbour_messages))
        if inputs.leader_message is not None:
            acc += inputs.leader_message
        r = acc / self.total
        x = inputs.measurement
        y = sum(c * v for c, v in zip(self.c, x))
        u = -sum(k * (v - c * r) for k, c, v in zip(self.k, self.c, x)) - self.integral_gain * self.z
        self.z += self.dt * (y - r)
        self.r = r
        return Command(u, y, r)

    def log(self):
        return {"r_m": self.r, "z": self.z}


def assert_same_series(a, b, *, fields: dict | None = None):
    for name in SIGNALS:
        assert np.array_equal(getattr(a, name), getattr(b, name), equal_nan=True), name
    renamed = fields or {}
    assert {renamed.get(k, k) for k in a.fields} == set(b.fields)
    for key, values in a.fields.items():
        assert np.array_equal(values, b.fields[renamed.get(key, key)], equal_nan=True), key


# --- alone: R = 1 through the reference dispatcher -------------------------------------------


def test_the_vectorized_example_alone_is_the_plain_per_agent_law_bit_for_bit():
    """The shipped example in the fast form, run alone (R = 1 through the reference dispatcher),
    gives the trajectory, metrics and logged fields of the same law written per agent in Python
    floats (numpy's sum of n < 8 numbers is Python's left-to-right sum)."""
    scenario = paper("duration=6")
    plain = run_scenario(scenario, law=PlainPD(-5.0))
    fast = run_scenario(scenario, law=example_law()(-5.0))
    assert fast.law == "pd_consensus" and fast.implementation == "reference"
    assert fast.series.law == "pd_consensus"
    assert_same_series(plain.series, fast.series)
    assert plain.metrics["agents"] == fast.metrics["agents"]
    assert np.abs(fast.series.output_m).max() > 0.01  # it moved


class VectorSpy(Law):
    """A vectorized law that records what it is handed; applies zero volts."""

    name = "vector_spy"
    vectorized = True
    seen: list = []

    def setup(self, context):
        self.context = context

    def step(self, inputs):
        VectorSpy.seen.append((self.context, inputs))
        return Command(np.zeros(inputs.measurement.shape[0]), inputs.measurement[:, 0].copy())


def test_a_vectorized_law_alone_is_handed_one_row_of_its_own_readings_and_its_in_neighbours_messages():
    VectorSpy.seen = []
    scenario = paper("duration=0.2", "analysis.window_start_s=0")
    run_scenario(scenario, law=VectorSpy)
    by_tick: dict = {}
    for context, inputs in VectorSpy.seen:
        name = context.name
        assert inputs.measurement.shape == (1, context.n_states) and not inputs.measurement.flags.writeable
        assert inputs.neighbour_messages.shape == ((1, 0) if name == "agent1" else (1, 1))
        assert (inputs.leader_message is not None) == (name == "agent1")
        if inputs.leader_message is not None:
            assert inputs.leader_message.shape == (1,)
        by_tick.setdefault(inputs.time_s, {})[name] = inputs
    ticks = sorted(by_tick)
    assert len(ticks) == 200
    for earlier, later in zip(ticks[:-1], ticks[1:]):  # agent2 hears agent1's reading of the period before
        assert by_tick[later]["agent2"].neighbour_messages[0, 0] == by_tick[earlier]["agent1"].measurement[0, 0]
        assert by_tick[later]["agent3"].neighbour_messages[0, 0] == by_tick[earlier]["agent2"].measurement[0, 0]


class WrongShape(Law):
    name = "wrong_shape"
    vectorized = True

    def step(self, inputs):
        return Command(np.zeros(3), 0.0)


def test_a_vectorized_law_returning_the_wrong_shape_is_a_law_error_naming_it():
    with pytest.raises(LawError, match=r"wrong_shape.*agent1.*voltage_v.*shape"):
        run_scenario(paper("duration=0.1", "analysis.window_start_s=0"), law=WrongShape)
