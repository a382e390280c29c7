"""The ``kind: network`` scenario schema (thesis Chapter 3): frozen pydantic models, unknown keys refused.

A network scenario describes the single-integrator network of eq. (3.1)-(3.2),

    x'(t) = -L(G) x(t) + B u(t) + D w(t),   y(t) = B^T x(t),

with the PI driver law (3.7)-(3.9) u = -gamma1 (y - c) - gamma2 z, z' = y - c. The thesis has
one driver (B = b) and one misbehaving agent (D = d); lists of either are the future-work
extension (Sec. 3.7). ``driver: null`` leaves the network without control input: eq. (3.3).

Every signal (the command c(t) and the disturbance w(t), unitless like the states) is a *sum of
terms*; a plain number is a constant, a single mapping is one term. Terms:

* ``constant``: ``value``
* ``step``: ``value`` for t >= ``time_s`` (0 before)
* ``sine``: ``amplitude`` sin(``frequency_rad_s`` t + ``phase_rad``)
* ``ramp``: ``slope`` (t - ``time_s``) for t >= ``time_s`` (0 before)
* ``piecewise_constant``: ``points: [[t0, v0], [t1, v1], ...]``: v_k on [t_k, t_k+1), 0 before t0
* ``piecewise_linear``: ``points``: linear interpolation, held at the end values outside

and any term may carry a window ``start_s`` / ``end_s`` (the term counts only on
[start_s, end_s)). Thus "1 + sin t" is ``[1.0, {type: sine, amplitude: 1.0}]``. Nothing is
ever evaluated as code.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal, Union

from pydantic import Field, field_validator, model_validator

from mjbench.scenario.schema_base import FiniteFloat, NonNegativeFloat, PositiveFloat, Strict

Node = Annotated[int, Field(ge=-1_000_000_000, le=1_000_000_000)]
MAX_NODES = 2000


# -- signals ------------------------------------------------------------------------------


class _Windowed(Strict):
    start_s: NonNegativeFloat | None = None
    end_s: NonNegativeFloat | None = None

    @model_validator(mode="after")
    def _window_order(self):
        if self.start_s is not None and self.end_s is not None and self.end_s <= self.start_s:
            raise ValueError(f"end_s ({self.end_s:g}) must be after start_s ({self.start_s:g})")
        return self


class ConstantTerm(_Windowed):
    """``value`` at all times (inside the window)."""

    type: Literal["constant"]
    value: FiniteFloat


class StepTerm(_Windowed):
    """0 before ``time_s``, ``value`` from ``time_s`` on."""

    type: Literal["step"]
    value: FiniteFloat
    time_s: NonNegativeFloat = 0.0


class SineTerm(_Windowed):
    """``amplitude`` sin(``frequency_rad_s`` t + ``phase_rad``); t in s, frequency in rad/s."""

    type: Literal["sine"]
    amplitude: FiniteFloat
    frequency_rad_s: Annotated[float, Field(ge=0.0, le=1e4, allow_inf_nan=False)] = 1.0
    phase_rad: FiniteFloat = 0.0


class RampTerm(_Windowed):
    """0 before ``time_s``, then ``slope`` (t - ``time_s``); slope in 1/s."""

    type: Literal["ramp"]
    slope: FiniteFloat
    time_s: NonNegativeFloat = 0.0


def _check_points(points: list[list[float]]) -> list[list[float]]:
    if not points:
        raise ValueError("points must list at least one [time_s, value] pair")
    for k, p in enumerate(points):
        if len(p) != 2:
            raise ValueError(f"points[{k}] must be a [time_s, value] pair, got {len(p)} numbers")
        if p[0] < 0:
            raise ValueError(f"points[{k}]: time_s must be >= 0")
    times = [p[0] for p in points]
    if any(b <= a for a, b in zip(times, times[1:])):
        raise ValueError("points must have strictly increasing times")
    return points


class PiecewiseConstantTerm(_Windowed):
    """``points`` = [[t_k, v_k], ...]: v_k on [t_k, t_k+1), the last value held, 0 before t_0."""

    type: Literal["piecewise_constant"]
    points: list[list[FiniteFloat]]

    _points = field_validator("points")(_check_points)


class PiecewiseLinearTerm(_Windowed):
    """``points`` = [[t_k, v_k], ...] joined linearly; v_0 before t_0, the last value after."""

    type: Literal["piecewise_linear"]
    points: list[list[FiniteFloat]]

    _points = field_validator("points")(_check_points)


Term = Annotated[
    Union[ConstantTerm, StepTerm, SineTerm, RampTerm, PiecewiseConstantTerm, PiecewiseLinearTerm],
    Field(discriminator="type"),
]


def _as_terms(value: Any) -> Any:
    """Shorthands: a number is a constant term (also inside a list), one mapping is a one-term list."""

    def one(item: Any) -> Any:
        if isinstance(item, (int, float)) and not isinstance(item, bool):
            return {"type": "constant", "value": float(item)}
        return item

    if isinstance(value, list):
        return [one(item) for item in value]
    if isinstance(value, dict) or (isinstance(value, (int, float)) and not isinstance(value, bool)):
        return [one(value)]
    return value


Signal = list[Term]
MAX_TERMS = 64


# -- graph --------------------------------------------------------------------------------


class PathGen(Strict):
    """v_1 - v_2 - ... - v_n."""

    type: Literal["path"]
    n: Annotated[int, Field(ge=1, le=MAX_NODES)]


class StarGen(Strict):
    """Node 1 (centre) joined to 2..n."""

    type: Literal["star"]
    n: Annotated[int, Field(ge=2, le=MAX_NODES)]


class RingGen(Strict):
    """The cycle 1 - 2 - ... - n - 1."""

    type: Literal["ring"]
    n: Annotated[int, Field(ge=3, le=MAX_NODES)]


class GridGen(Strict):
    """rows x cols lattice; node (r, c) is r * cols + c + 1."""

    type: Literal["grid"]
    rows: Annotated[int, Field(ge=1, le=200)]
    cols: Annotated[int, Field(ge=1, le=200)]

    @model_validator(mode="after")
    def _size(self):
        if self.rows * self.cols > MAX_NODES:
            raise ValueError(f"rows x cols = {self.rows * self.cols} nodes; at most {MAX_NODES}")
        return self


class RandomTreeGen(Strict):
    """A uniformly random labelled tree on 1..n (Pruefer code); ``seed`` fixes it."""

    type: Literal["random_tree"]
    n: Annotated[int, Field(ge=1, le=MAX_NODES)]
    seed: Annotated[int, Field(ge=0)] = 0


class RandomConnectedGen(Strict):
    """A random tree on 1..n plus ``extra_edges`` further edges chosen uniformly; always connected."""

    type: Literal["random_connected"]
    n: Annotated[int, Field(ge=1, le=MAX_NODES)]
    extra_edges: Annotated[int, Field(ge=0, le=100_000)] = 0
    seed: Annotated[int, Field(ge=0)] = 0


Generator = Annotated[
    Union[PathGen, StarGen, RingGen, GridGen, RandomTreeGen, RandomConnectedGen], Field(discriminator="type")
]


class GraphSpec(Strict):
    """An undirected, connected graph: an edge list of node labels, or a generator (not both).

    ``nodes`` may add labels without edges (only useful for the one-node graph).
    """

    edges: list[list[Node]] | None = None
    nodes: list[Node] = []
    generator: Generator | None = None

    @model_validator(mode="after")
    def _one_source(self):
        if (self.edges is None) == (self.generator is None):
            raise ValueError("give exactly one of edges: [[i, j], ...] or generator: {type: path|star|ring|grid|random_tree|random_connected, ...}")
        if self.generator is not None and self.nodes:
            raise ValueError("nodes goes with edges, not with a generator")
        if self.edges is not None:
            if not self.edges and not self.nodes:
                raise ValueError("edges is empty; a graph needs at least one node (use nodes: [1] for a single agent)")
            for k, e in enumerate(self.edges):
                if len(e) != 2:
                    raise ValueError(f"edges[{k}] must be a pair [i, j], got {len(e)} labels")
            count = len({v for e in self.edges for v in e} | set(self.nodes))
            if count > MAX_NODES:
                raise ValueError(f"{count} nodes; at most {MAX_NODES}")
        return self


# -- initial state, integrator, output, placement ----------------------------------------


class UniformInit(Strict):
    """x_i(0) drawn independently and uniformly from [low, high) with the scenario's seed."""

    type: Literal["uniform"]
    low: FiniteFloat = -1.0
    high: FiniteFloat = 1.0

    @model_validator(mode="after")
    def _order(self):
        if self.high < self.low:
            raise ValueError(f"high ({self.high:g}) must be >= low ({self.low:g})")
        return self


class ConstantInit(Strict):
    """Every x_i(0) = ``value``."""

    type: Literal["constant"]
    value: FiniteFloat = 0.0


class ValuesInit(Strict):
    """x(0) given per node label; every node must be listed."""

    type: Literal["values"]
    values: dict[Node, FiniteFloat]


InitialX = Annotated[Union[UniformInit, ConstantInit, ValuesInit], Field(discriminator="type")]


class InitialState(Strict):
    """x(0) (``x``) and the driver integrators z(0) (``z``, one value for every driver)."""

    x: InitialX = UniformInit(type="uniform")
    z: FiniteFloat = 0.0

    @field_validator("x", mode="before")
    @classmethod
    def _x_shorthand(cls, value: Any) -> Any:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return {"type": "constant", "value": float(value)}
        return value


class IntegratorSpec(Strict):
    """How (3.12) is integrated.

    * ``exact`` (default): every supported signal is, between its breakpoints, a sum of an
      affine part and sinusoids, i.e. the output of a small linear exosystem; the closed loop
      augmented with it is integrated with the matrix exponential (scipy ``expm``, Pade
      scaling-and-squaring), exact up to round-off (relative ~1e-13 over a run).
    * ``adaptive``: scipy ``solve_ivp`` (``DOP853``, ``rtol``, ``atol``) on the literal
      equations (3.1), (3.2), (3.7)-(3.9), restarted at every breakpoint of c and w.
    """

    method: Literal["exact", "adaptive"] = "exact"
    rtol: Annotated[float, Field(ge=1e-14, le=1e-2)] = 1e-10
    atol: Annotated[float, Field(ge=1e-16, le=1e-2)] = 1e-12


class OutputSpec(Strict):
    """``samples`` equally spaced output times on [0, duration_s]; ``figures`` on/off."""

    samples: Annotated[int, Field(ge=2, le=200_001)] = 2001
    figures: bool = True


class PlacementSpec(Strict):
    """Driver placement (beyond the thesis): choose ``drivers`` driver nodes.

    * ``misbehaving``: the agents that may misbehave; ``scenario`` (default) = the scenario's
      misbehaving agents, ``all`` = every agent, or a list of labels.
    * ``mode``: ``any_one`` = the worst case over which one of them misbehaves (with |w| =
      ``disturbance``); ``simultaneous`` = all of them at once, each with ``disturbance``.
    * ``candidates``: where a driver may go (``all`` or a list); ``exclude_misbehaving``
      forbids putting a driver on an agent that may misbehave.
    * ``method``: ``exact`` (every subset), ``greedy`` (one driver at a time, then a 1-swap
      local search to report the gap), ``auto`` = exact when at most ``max_subsets`` subsets.
    * ``top``: how many driver sets placement.json lists for k >= 2 (k = 1: always the whole ranking).
    """

    drivers: Annotated[int, Field(ge=1, le=64)] = 1
    misbehaving: Literal["scenario", "all"] | list[Node] = "scenario"
    mode: Literal["any_one", "simultaneous"] = "any_one"
    disturbance: FiniteFloat = 1.0
    candidates: Literal["all"] | list[Node] = "all"
    exclude_misbehaving: bool = False
    method: Literal["auto", "exact", "greedy"] = "auto"
    max_subsets: Annotated[int, Field(ge=1, le=10_000_000)] = 200_000
    top: Annotated[int, Field(ge=1, le=100_000)] = 20


# -- the scenario ---------------------------------------------------------------------------


class NetworkScenario(Strict):
    """A ``kind: network`` scenario (thesis Chapter 3). Units: time in s; states unitless."""

    kind: Literal["network"]
    name: Annotated[str, Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")] = "network"
    description: str = ""
    graph: GraphSpec
    driver: Node | list[Node] | None
    misbehaving: Node | list[Node]
    gamma1: PositiveFloat = 1.0
    gamma2: PositiveFloat = 1.0
    command: Signal = Field(default_factory=lambda: [ConstantTerm(type="constant", value=0.0)])
    disturbance: Signal = Field(default_factory=lambda: [ConstantTerm(type="constant", value=1.0)])
    disturbance_by_node: dict[Node, Signal] = {}
    initial_state: InitialState = InitialState()
    seed: Annotated[int, Field(ge=0)] = 0
    duration_s: Annotated[float, Field(gt=0.0, le=1e7, allow_inf_nan=False)] = 100.0
    integrator: IntegratorSpec = IntegratorSpec()
    output: OutputSpec = OutputSpec()
    placement: PlacementSpec | None = None

    @field_validator("command", "disturbance", mode="before")
    @classmethod
    def _signal_shorthand(cls, value: Any) -> Any:
        return _as_terms(value)

    @field_validator("disturbance_by_node", mode="before")
    @classmethod
    def _signals_shorthand(cls, value: Any) -> Any:
        if isinstance(value, dict):
            return {k: _as_terms(v) for k, v in value.items()}
        return value

    @field_validator("command", "disturbance")
    @classmethod
    def _signal_size(cls, value: list) -> list:
        if not value:
            raise ValueError("a signal needs at least one term (write 0 for zero)")
        if len(value) > MAX_TERMS:
            raise ValueError(f"{len(value)} terms; at most {MAX_TERMS}")
        return value

    @property
    def drivers(self) -> list[int]:
        """Driver labels (empty: no control input)."""
        if self.driver is None:
            return []
        return [self.driver] if isinstance(self.driver, int) else list(self.driver)

    @property
    def misbehaving_agents(self) -> list[int]:
        return [self.misbehaving] if isinstance(self.misbehaving, int) else list(self.misbehaving)

    @model_validator(mode="after")
    def _lists(self):
        drivers, bad = self.drivers, self.misbehaving_agents
        if isinstance(self.driver, list) and not drivers:
            raise ValueError("driver: an empty list; write driver: null for no control input")
        if len(set(drivers)) != len(drivers):
            raise ValueError(f"driver: {drivers} repeats a node; drivers must be distinct")
        if not bad:
            raise ValueError("misbehaving: name at least one agent")
        if len(set(bad)) != len(bad):
            raise ValueError(f"misbehaving: {bad} repeats a node")
        extra = sorted(set(self.disturbance_by_node) - set(bad))
        if extra:
            raise ValueError(f"disturbance_by_node names {extra}, which are not misbehaving agents {bad}")
        return self
