"""Scenario sections for the network and the controller: graph, leader, gains, adaptation, analysis.

Thesis references: graph and leader gains (Sec. 2.2, Assumption 4), the leader
y0' = -y0 + c(t) (eq. 2.25), Table 2.4 gains, the adaptation switched on by hand
(Sec. 2.6, shaded in Figs. 2.4-2.10).
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import Field, model_validator
from pydantic import Strict as PydanticStrict

from mjbench.scenario.schema_base import FiniteFloat, NonNegativeFloat, PositiveFloat, Strict

AgentName = Annotated[str, Field(pattern=r"^[A-Za-z][A-Za-z0-9_]{0,31}$")]


class GraphConfig(Strict):
    """The directed communication graph.

    ``edges`` are ``[sender, receiver]`` pairs: the receiver uses the sender's reference output
    y_rj (a_ij = ``weight``, default 1). ``leader_edges`` lists the agents that receive the
    leader's output y0 (k_i = 1). ``preset: chain`` (leader -> 1 -> 2 -> 3, the default) or
    ``ring`` (leader -> 1 -> 2 -> 3 -> 1) fills both from the cart order instead.
    """

    preset: Literal["chain", "ring", "none"] = "chain"
    edges: tuple[Annotated[tuple[AgentName, AgentName], PydanticStrict(False)], ...] = Field(default=(), strict=False)
    weights: tuple[PositiveFloat, ...] = Field(default=(), strict=False)
    leader_edges: tuple[AgentName, ...] = Field(default=(), strict=False)

    @model_validator(mode="after")
    def _preset_or_edges(self) -> "GraphConfig":
        if self.preset != "none" and (self.edges or self.leader_edges):
            raise ValueError("give either preset: chain|ring or edges + leader_edges (with preset: none), not both")
        if self.preset == "none" and not self.leader_edges:
            raise ValueError("with preset: none, leader_edges must name at least one agent that receives the leader")
        if self.weights and len(self.weights) != len(self.edges):
            raise ValueError(f"weights has {len(self.weights)} entries but edges has {len(self.edges)}")
        return self


class CommandConfig(Strict):
    """The leader's command c(t) (m).

    * ``square`` (the thesis): 0 before ``start_s``, then +``amplitude_m`` for ``half_period_s``,
      -``amplitude_m`` for ``half_period_s``, and so on (thesis: 0.10 m, 70 s, from 10 s);
    * ``step``: ``amplitude_m`` from ``start_s`` on;
    * ``sine``: ``amplitude_m`` sin(2 pi (t - start_s) / (2 ``half_period_s``)) from ``start_s``;
    * ``ramp``: ``slope_m_per_s`` (t - start_s) from ``start_s``, held at +/-``amplitude_m``;
    * ``constant``: ``amplitude_m`` at all times.
    """

    kind: Literal["square", "step", "sine", "ramp", "constant"] = "square"
    amplitude_m: Annotated[float, Field(ge=-1.0, le=1.0)] = 0.10
    half_period_s: PositiveFloat = 70.0
    start_s: NonNegativeFloat = 10.0
    slope_m_per_s: FiniteFloat = 0.01


class LeaderConfig(Strict):
    """The leader y0' = (-y0 + c(t)) / tau (eq. 2.25 with tau = 1 s), unknown to the agents."""

    time_constant_s: PositiveFloat = 1.0
    command: CommandConfig = CommandConfig()


class AgentGains(Strict):
    """Gains of one agent (Table 2.4 layout). sigma(x) is [1, x] (bias + every state)."""

    K1: tuple[FiniteFloat, ...] = Field(strict=False)
    K2: FiniteFloat
    gamma_w: tuple[PositiveFloat, ...] = Field(strict=False)


class ControllerConfig(Strict):
    """Controller gains. ``gains: thesis`` takes Table 2.4 by pendulum kind (long, none, medium);
    ``agents`` overrides per agent; ``lqr`` designs K1, K2 for carts without thesis gains.
    ``implementation``: ``reference`` (readable, per-agent numpy; the oracle), ``fast`` (the same
    law compiled to C, bit-identical on this machine; no faults), or ``auto`` (fast when the
    scenario has no faults and a C compiler is there, else reference).
    ``law``: the control law by registered name (``mjbench laws`` lists them; default the
    thesis' Table 2.1), with its ``law_settings``; the gains above are what every law's
    context carries. A law the kernel does not compile runs in Python (``auto``)."""

    implementation: Literal["auto", "reference", "fast"] = "auto"
    law: Annotated[str, Field(pattern=r"^[A-Za-z_][A-Za-z0-9_]{0,63}$")] = "thesis"
    law_settings: dict[Annotated[str, Field(pattern=r"^[A-Za-z_][A-Za-z0-9_]{0,63}$")], Any] = Field(default={}, strict=False)
    gains: Literal["thesis", "lqr"] = "thesis"
    agents: dict[AgentName, AgentGains] = {}
    lqr_state_weight: tuple[PositiveFloat, ...] = Field(default=(), strict=False)
    lqr_integrator_weight: PositiveFloat = 100.0
    lqr_input_weight: PositiveFloat = 1.0
    default_gamma_w: PositiveFloat = 5.0
    w_max: PositiveFloat = 2.0
    projection_epsilon: Annotated[float, Field(gt=0.0, le=10.0)] = 0.01
    lyapunov_q_scale: PositiveFloat = 1.0


class AdaptationConfig(Strict):
    """Adaptive augmentation: ``off``, ``on`` from the start, or ``switch`` on at ``switch_time_s``."""

    mode: Literal["off", "on", "switch"] = "on"
    switch_time_s: NonNegativeFloat = 10.0


class AnalysisConfig(Strict):
    """Metric window [start_s, end_s] (default: after the 10 s initialisation to the end)."""

    window_start_s: NonNegativeFloat = 10.0
    window_end_s: PositiveFloat | None = None


class DesignCheckConfig(Strict):
    """``force: true`` runs a scenario even when a design check fails (the failure is still recorded)."""

    force: bool = False


class OutputConfig(Strict):
    """What a run keeps: time series sampled every ``record_period_s``."""

    record_period_s: PositiveFloat = 0.01
