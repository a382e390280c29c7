"""The leader y0' = -y0 + c(t) (eq. 2.25) and its commands."""

import math

import pytest

from mjbench.scenario.control_schema import CommandConfig, LeaderConfig
from mjbench.sim.leader import Leader, command_value


def test_thesis_square_wave():
    """c = 0 before 10 s, +0.10 m on [10, 80), -0.10 on [80, 150), ... (thesis, below eq. 2.25)."""
    c = CommandConfig()
    assert command_value(c, 9.999) == 0.0
    assert command_value(c, 10.0) == 0.10 and command_value(c, 79.999) == 0.10
    assert command_value(c, 80.0) == -0.10 and command_value(c, 149.999) == -0.10
    assert command_value(c, 150.0) == 0.10
    assert command_value(c, 499.0) == 0.10  # [430, 500): k = 7, positive


@pytest.mark.parametrize(
    "kind, t, expected",
    [
        ("step", 12.0, 0.10),
        ("sine", 10.0 + 35.0, 0.10),  # quarter of a 140 s period
        ("ramp", 15.0, 0.05),  # 0.01 m/s for 5 s
        ("ramp", 100.0, 0.10),  # held at the amplitude
        ("constant", 0.0, 0.10),
    ],
)
def test_other_commands(kind, t, expected):
    assert command_value(CommandConfig(kind=kind), t) == pytest.approx(expected)


def test_leader_step_response_is_exact_first_order():
    period = 1e-3
    leader = Leader(LeaderConfig(command=CommandConfig(kind="step", start_s=0.0)), period)
    for k in range(2000):
        leader.advance(k * period)
    assert leader.output_m == pytest.approx(0.10 * (1 - math.exp(-2.0)), rel=1e-12)
