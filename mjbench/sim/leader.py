"""The leader: y0' = (-y0 + c(t)) / tau (thesis eq. 2.25, tau = 1 s), and its command c(t).

The agents never see this model; only y0 reaches the leader's out-neighbours. Over one
control period T the command is held (it is piecewise constant for the thesis' square
wave, whose switching times are whole multiples of T), so the update is exact:

    y0(t + T) = exp(-T / tau) y0(t) + (1 - exp(-T / tau)) c(t).
"""

from __future__ import annotations

import math

from mjbench.scenario.control_schema import CommandConfig, LeaderConfig


def command_value(command: CommandConfig, t: float) -> float:
    """c(t) in metres (see :class:`CommandConfig` for the shapes)."""
    if command.kind == "constant":
        return command.amplitude_m
    if t < command.start_s:
        return 0.0
    elapsed = t - command.start_s
    if command.kind == "square":
        # +A on [start, start + h), -A on [start + h, start + 2h), ... (thesis: 10 + 70 k)
        half_periods = math.floor(elapsed / command.half_period_s + 1e-12)
        return command.amplitude_m if half_periods % 2 == 0 else -command.amplitude_m
    if command.kind == "step":
        return command.amplitude_m
    if command.kind == "sine":
        return command.amplitude_m * math.sin(math.pi * elapsed / command.half_period_s)
    if command.kind == "ramp":
        limit = abs(command.amplitude_m)
        return max(-limit, min(limit, command.slope_m_per_s * elapsed))
    raise ValueError(f"unknown command kind {command.kind!r}")


class Leader:
    """The leader's state y0 (m), advanced exactly over each control period."""

    def __init__(self, config: LeaderConfig, period_s: float):
        self.config = config
        self.decay = math.exp(-period_s / config.time_constant_s)
        self.output_m = 0.0

    def command(self, t: float) -> float:
        return command_value(self.config.command, t)

    def advance(self, t: float) -> None:
        """From t to t + T with c(t) held."""
        self.output_m = self.decay * self.output_m + (1.0 - self.decay) * self.command(t)
