"""The closed-loop network of thesis Sec. 3.3-3.4 as matrices: B, D, J, A_g, B_g.

With n agents, p drivers (columns of B are unit vectors b_k) and q misbehaving agents
(columns of D are unit vectors d_l):

    x' = -L x + B u + D w,   y = B^T x                                   (3.1), (3.2)
    u  = -gamma1 (y - 1_p c) - gamma2 z,   z' = y - 1_p c                (3.7)-(3.9)
    J  = L + gamma1 B B^T                                                 (3.10)
    eta = [x; z],  eta' = A_g eta + B_g u*,  u* = [c; w_1..w_q]           (3.12)
    A_g = [[-J, -gamma2 B], [B^T, 0]],  B_g = [[gamma1 B 1_p, D], [-1_p, 0]]

The thesis has p = q = 1 (B = b, D = d); p = 0 is the uncontrolled network (3.3), where
A_g = -L and B_g = [0, D]. Shapes: A_g (n+p, n+p), B_g (n+p, 1+q).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Sequence

import numpy as np

from mjbench.errors import MjbenchInputError
from mjbench.network import graphs as G
from mjbench.network import schema as S
from mjbench.network.signals import Signal, constant_signal


@dataclass(frozen=True)
class NetworkSystem:
    """A network, its driver and misbehaving agents, the PI gains and the inputs.

    Attributes:
        graph: the undirected connected graph G.
        drivers: driver node *indices* (p of them, distinct; empty = no control input).
        misbehaving: misbehaving node indices (q >= 1, distinct).
        gamma1, gamma2: PI gains (> 0) of (3.7).
        command: c(t); disturbances: w_l(t), one per misbehaving agent.
    """

    graph: G.Graph
    drivers: tuple[int, ...]
    misbehaving: tuple[int, ...]
    gamma1: float = 1.0
    gamma2: float = 1.0
    command: Signal = None  # type: ignore[assignment]
    disturbances: tuple[Signal, ...] = ()

    def __post_init__(self):
        if self.command is None:
            object.__setattr__(self, "command", constant_signal(0.0))
        if not self.disturbances:
            object.__setattr__(self, "disturbances", tuple(constant_signal(1.0) for _ in self.misbehaving))
        if len(self.disturbances) != len(self.misbehaving):
            raise ValueError("one disturbance signal per misbehaving agent")

    @staticmethod
    def build(graph: G.Graph, drivers: Sequence[int], misbehaving: Sequence[int], gamma1: float = 1.0,
              gamma2: float = 1.0, command: float | Signal = 0.0, disturbance: float | Signal | Sequence = 1.0,
              by_label: bool = True) -> "NetworkSystem":
        """Convenience constructor from node labels (``by_label``) or indices and plain numbers."""
        to_index = graph.index if by_label else (lambda v: int(v))
        cmd = command if isinstance(command, Signal) else constant_signal(command)
        bad = tuple(to_index(v) for v in misbehaving)
        if isinstance(disturbance, (int, float, Signal)):
            disturbance = [disturbance] * len(bad)
        dist = tuple(w if isinstance(w, Signal) else constant_signal(w) for w in disturbance)
        return NetworkSystem(graph, tuple(to_index(v) for v in drivers), bad, float(gamma1), float(gamma2), cmd, dist)

    # -- sizes and incidence vectors ----------------------------------------------------
    @property
    def n(self) -> int:
        return self.graph.n

    @property
    def p(self) -> int:
        return len(self.drivers)

    @property
    def q(self) -> int:
        return len(self.misbehaving)

    @cached_property
    def B(self) -> np.ndarray:
        """(n, p): column k is the unit vector b_k of driver k."""
        out = np.zeros((self.n, self.p))
        out[list(self.drivers), range(self.p)] = 1.0
        return out

    @cached_property
    def D(self) -> np.ndarray:
        """(n, q): column l is the unit vector d_l of misbehaving agent l."""
        out = np.zeros((self.n, self.q))
        out[list(self.misbehaving), range(self.q)] = 1.0
        return out

    @property
    def b(self) -> np.ndarray:
        """(n,): the thesis' b (one driver only)."""
        if self.p != 1:
            raise ValueError("b is defined for exactly one driver")
        return self.B[:, 0]

    @property
    def d(self) -> np.ndarray:
        """(n,): the thesis' d (one misbehaving agent only)."""
        if self.q != 1:
            raise ValueError("d is defined for exactly one misbehaving agent")
        return self.D[:, 0]

    # -- matrices of Sec. 3.4 -----------------------------------------------------------
    @cached_property
    def J(self) -> np.ndarray:
        """J = L(G) + gamma1 B B^T, (n, n); positive definite when p >= 1 and G is connected."""
        return self.graph.laplacian + self.gamma1 * self.B @ self.B.T

    @cached_property
    def A_g(self) -> np.ndarray:
        """A_g of (3.12), (n+p, n+p)."""
        n, p = self.n, self.p
        a = np.zeros((n + p, n + p))
        a[:n, :n] = -self.J
        a[:n, n:] = -self.gamma2 * self.B
        a[n:, :n] = self.B.T
        return a

    @cached_property
    def B_g(self) -> np.ndarray:
        """B_g of (3.12), (n+p, 1+q); columns: command c, then the disturbances w_l."""
        n, p, q = self.n, self.p, self.q
        out = np.zeros((n + p, 1 + q))
        out[:n, 0] = self.gamma1 * self.B.sum(axis=1)
        out[:n, 1:] = self.D
        out[n:, 0] = -1.0
        return out

    def inputs(self, t) -> np.ndarray:
        """u*(t) = [c(t), w_1(t), ..., w_q(t)]; shape (1+q,) or (len(t), 1+q)."""
        values = [self.command(t)] + [w(t) for w in self.disturbances]
        return np.stack([np.asarray(v, dtype=float) for v in values], axis=-1)

    @property
    def signals(self) -> tuple[Signal, ...]:
        return (self.command, *self.disturbances)

    def rhs_literal(self, t: float, x: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(x', z') from (3.1), (3.2), (3.7)-(3.9) written term by term (no A_g)."""
        c = self.command(t)
        y = x[list(self.drivers)] if self.p else np.zeros(0)
        e = y - c  # (3.8), one per driver
        u = -self.gamma1 * e - self.gamma2 * z  # (3.7)
        xdot = -self.graph.laplacian @ x  # -L(G) x
        for k, i in enumerate(self.drivers):
            xdot[i] += u[k]  # + b u
        for l, i in enumerate(self.misbehaving):
            xdot[i] += self.disturbances[l](t)  # + d w
        return xdot, e  # z' = e (3.9)

    # -- labels -------------------------------------------------------------------------
    def label(self, index: int) -> int:
        return self.graph.labels[index]


# -- from a scenario ------------------------------------------------------------------------


def build_graph(spec: S.GraphSpec) -> G.Graph:
    """The graph a scenario's ``graph`` section describes (connectedness is checked)."""
    if spec.edges is not None:
        graph = G.Graph.from_edges(spec.edges, nodes=spec.nodes)
    else:
        gen = spec.generator
        if isinstance(gen, S.PathGen):
            graph = G.path_graph(gen.n)
        elif isinstance(gen, S.StarGen):
            graph = G.star_graph(gen.n)
        elif isinstance(gen, S.RingGen):
            graph = G.ring_graph(gen.n)
        elif isinstance(gen, S.GridGen):
            graph = G.grid_graph(gen.rows, gen.cols)
        elif isinstance(gen, S.RandomTreeGen):
            graph = G.random_tree(gen.n, np.random.default_rng(gen.seed))
        elif isinstance(gen, S.RandomConnectedGen):
            graph = G.random_connected(gen.n, gen.extra_edges, np.random.default_rng(gen.seed))
        else:  # pragma: no cover - the schema's union is closed
            raise TypeError(gen)
    if not graph.is_connected:
        comps = graph.components_without_nodes([])
        raise MjbenchInputError(
            f"graph: is not connected ({len(comps)} components, e.g. {[graph.labels[i] for i in comps[-1][:6]]}); "
            "Chapter 3 assumes a connected graph"
        )
    return graph


def system_from_scenario(scenario: S.NetworkScenario, graph: G.Graph | None = None) -> NetworkSystem:
    """The :class:`NetworkSystem` of a validated scenario (node labels checked here)."""
    graph = graph or build_graph(scenario.graph)
    drivers = tuple(_node(graph, v, "driver") for v in scenario.drivers)
    bad = tuple(_node(graph, v, "misbehaving") for v in scenario.misbehaving_agents)
    by_node = scenario.disturbance_by_node
    dist = tuple(Signal(by_node.get(v, scenario.disturbance)) for v in scenario.misbehaving_agents)
    return NetworkSystem(graph, drivers, bad, scenario.gamma1, scenario.gamma2, Signal(scenario.command), dist)


def initial_state(scenario: S.NetworkScenario, system: NetworkSystem) -> np.ndarray:
    """eta(0) = [x(0); z(0)], shape (n + p,); uniform draws use ``numpy.random.default_rng(seed)``."""
    spec = scenario.initial_state.x
    n = system.n
    if isinstance(spec, S.UniformInit):
        x0 = np.random.default_rng(scenario.seed).uniform(spec.low, spec.high, size=n)
    elif isinstance(spec, S.ConstantInit):
        x0 = np.full(n, spec.value)
    else:
        missing = [v for v in system.graph.labels if v not in spec.values]
        unknown = [v for v in spec.values if v not in system.graph.labels]
        if unknown:
            raise MjbenchInputError(f"initial_state.x.values: nodes {unknown} are not in the graph")
        if missing:
            raise MjbenchInputError(f"initial_state.x.values: give a value for every node; missing {missing[:10]}")
        x0 = np.array([spec.values[v] for v in system.graph.labels], dtype=float)
    return np.concatenate([x0, np.full(system.p, scenario.initial_state.z)])


def _node(graph: G.Graph, label: int, key: str) -> int:
    try:
        return graph.index(label)
    except MjbenchInputError as error:
        raise MjbenchInputError(f"{key}: {error}") from None
