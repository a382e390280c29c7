"""The fixed directed communication graph of the network (thesis Sec. 2.2, Assumption 4).

Conventions (thesis Sec. 2.2):

* An edge ``(j, i)`` means agent ``i`` *receives* from agent ``j``; its weight is ``a_ij``
  (1 in the thesis, any positive number allowed here). No self loops, no repeated edges.
* ``A = [a_ij]`` (N, N), so row ``i`` lists what agent ``i`` listens to.
* In-degree ``d_i = sum_j a_ij``; leader gain ``k_i = 1`` if agent ``i`` receives the
  leader's output ``y_0`` (edge ``(v_0, v_i)`` of the augmented graph), else 0.
* ``F = diag(1 / (d_i + k_i))`` (below eq. 2.9). Every agent must hear someone
  (``d_i + k_i > 0``), otherwise eq. 2.7 and 2.19 are undefined.
* Assumption 4: the augmented graph (agents plus leader ``v_0``) has a spanning tree rooted
  at the leader, i.e. every agent is reachable from the leader along directed edges.
* The agent-wise condition (2.15) needs ``rho(F A)``, the spectral radius of ``F A``.

The thesis does not list the edges of its Fig. 2.3; :func:`chain` is the project default
and :func:`ring` a cyclic alternative (docs/controller.md). For networks of
N carts there are also :func:`star` and :func:`random_spanning_tree`.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

Edge = tuple[str, str, float]
"""(sender j, receiver i, weight a_ij)."""


@dataclass(frozen=True)
class CommunicationGraph:
    """A fixed directed graph over named agents plus a leader (thesis Sec. 2.2).

    Attributes:
        names: agent names, in the order used for every matrix and vector (N agents).
        edges: ``(j, i)`` or ``(j, i, a_ij)`` items, "agent i receives from agent j";
            normalized to ``(j, i, float(a_ij))`` with default weight 1.
        leader_connected: names of the agents that receive ``y_0`` (``k_i = 1``).

    Raises:
        ValueError: empty or repeated names, an unknown name, a self loop, a repeated
            edge, a non-positive or non-finite weight, or an agent with ``d_i + k_i = 0``.
    """

    names: tuple[str, ...]
    edges: tuple[Edge, ...]
    leader_connected: frozenset[str]

    def __post_init__(self) -> None:
        names = tuple(str(n) for n in self.names)
        if not names:
            raise ValueError("CommunicationGraph needs at least one agent name")
        if len(set(names)) != len(names):
            raise ValueError(f"agent names must be unique, got {names}")
        known = set(names)
        normalized: list[Edge] = []
        seen: set[tuple[str, str]] = set()
        for item in self.edges:
            if len(item) == 2:
                j, i = item  # type: ignore[misc]
                w = 1.0
            elif len(item) == 3:
                j, i, w = item  # type: ignore[misc]
            else:
                raise ValueError(f"an edge is (sender, receiver) or (sender, receiver, weight), got {item!r}")
            j, i, w = str(j), str(i), float(w)
            for who in (j, i):
                if who not in known:
                    raise ValueError(f"edge {j!r} -> {i!r} names unknown agent {who!r}; known agents: {names}")
            if j == i:
                raise ValueError(f"self loop {j!r} -> {i!r} is not allowed (a_ii = 0, thesis Sec. 2.2)")
            if (j, i) in seen:
                raise ValueError(f"repeated edge {j!r} -> {i!r} is not allowed (thesis Sec. 2.2)")
            if not np.isfinite(w) or w <= 0.0:
                raise ValueError(f"edge {j!r} -> {i!r} has weight {w}; weights a_ij must be finite and > 0")
            seen.add((j, i))
            normalized.append((j, i, w))
        leaders = frozenset(str(n) for n in self.leader_connected)
        unknown = sorted(leaders - known)
        if unknown:
            raise ValueError(f"leader_connected names unknown agents {unknown}; known agents: {names}")
        object.__setattr__(self, "names", names)
        object.__setattr__(self, "edges", tuple(normalized))
        object.__setattr__(self, "leader_connected", leaders)
        deaf = [n for n, d, k in zip(names, self.in_degree, self.leader_gains) if d + k <= 0.0]
        if deaf:
            raise ValueError(
                f"agents {deaf} receive from nobody (d_i + k_i = 0): F = diag(1/(d_i + k_i)) and "
                "eq. 2.7 / 2.19 are undefined; give each an in-neighbour or a leader link"
            )

    # --- sizes and lookup -------------------------------------------------------------

    @property
    def n_agents(self) -> int:
        """N, the number of agents (leader excluded)."""
        return len(self.names)

    def index(self, agent: str | int) -> int:
        """The row/column index of ``agent`` (a name, or an index that is checked)."""
        if isinstance(agent, (int, np.integer)):
            if not 0 <= int(agent) < self.n_agents:
                raise ValueError(f"agent index {agent} out of range 0..{self.n_agents - 1}")
            return int(agent)
        try:
            return self.names.index(str(agent))
        except ValueError:
            raise ValueError(f"unknown agent {agent!r}; known agents: {self.names}") from None

    # --- matrices (thesis Sec. 2.2 and below eq. 2.9) ----------------------------------

    @property
    def adjacency(self) -> np.ndarray:
        """A (N, N) with ``A[i, j] = a_ij`` (agent i receives from j); a fresh array."""
        A = np.zeros((self.n_agents, self.n_agents))
        for j, i, w in self.edges:
            A[self.names.index(i), self.names.index(j)] = w
        return A

    @property
    def in_degree(self) -> np.ndarray:
        """d (N,), ``d_i = sum_j a_ij``."""
        return self.adjacency.sum(axis=1)

    @property
    def leader_gains(self) -> np.ndarray:
        """k (N,), ``k_i = 1`` for leader-connected agents, else 0."""
        return np.array([1.0 if n in self.leader_connected else 0.0 for n in self.names])

    @property
    def F(self) -> np.ndarray:
        """F = diag(1 / (d_i + k_i)) (N, N)."""
        return np.diag(1.0 / (self.in_degree + self.leader_gains))

    def rho_FA(self) -> float:
        """The spectral radius rho(F A) of condition (2.15) (dimensionless)."""
        return float(np.max(np.abs(np.linalg.eigvals(self.F @ self.adjacency))))

    # --- per-agent view, what one agent's controller may use ---------------------------

    def in_neighbours(self, agent: str | int) -> tuple[str, ...]:
        """Names of the agents ``j in N_i`` that ``agent`` receives from, in ``names`` order."""
        i = self.index(agent)
        row = self.adjacency[i]
        return tuple(self.names[j] for j in range(self.n_agents) if row[j] != 0.0)

    def in_weights(self, agent: str | int) -> tuple[float, ...]:
        """The weights ``a_ij`` matching :meth:`in_neighbours` element by element."""
        i = self.index(agent)
        row = self.adjacency[i]
        return tuple(float(row[j]) for j in range(self.n_agents) if row[j] != 0.0)

    def leader_gain(self, agent: str | int) -> int:
        """``k_i`` in {0, 1} of one agent."""
        return int(self.names[self.index(agent)] in self.leader_connected)

    # --- Assumption 4 ------------------------------------------------------------------

    def unreachable_from_leader(self) -> tuple[str, ...]:
        """Agents with no directed path from the leader in the augmented graph (empty = OK)."""
        out: dict[str, list[str]] = {n: [] for n in self.names}
        for j, i, _ in self.edges:
            out[j].append(i)
        reached = set(self.leader_connected)
        queue = deque(self.leader_connected)
        while queue:
            for nxt in out[queue.popleft()]:
                if nxt not in reached:
                    reached.add(nxt)
                    queue.append(nxt)
        return tuple(n for n in self.names if n not in reached)

    @property
    def satisfies_assumption4(self) -> bool:
        """True if the augmented graph has a spanning tree rooted at the leader (Assumption 4)."""
        return not self.unreachable_from_leader()

    def check_assumption4(self) -> None:
        """Raise ValueError naming the agents the leader cannot reach (Assumption 4)."""
        missing = self.unreachable_from_leader()
        if missing:
            raise ValueError(
                f"Assumption 4 fails: agents {list(missing)} are not reachable from the leader; "
                "the augmented graph has no spanning tree rooted at v_0"
            )

    # --- factories ---------------------------------------------------------------------

    @classmethod
    def from_edges(
        cls, names: Sequence[str], edges: Iterable[tuple], leader_connected: Iterable[str]
    ) -> CommunicationGraph:
        """Build from any iterables (see the class docstring for the edge format)."""
        return cls(
            names=tuple(names), edges=tuple(tuple(e) for e in edges), leader_connected=frozenset(leader_connected)
        )

    def to_dict(self) -> dict:
        """JSON-safe description: names, edges [j, i, a_ij], leader-connected names, rho(FA)."""
        return {
            "names": list(self.names),
            "edges": [[j, i, w] for j, i, w in self.edges],
            "leader_connected": [n for n in self.names if n in self.leader_connected],
            "rho_FA": self.rho_FA(),
        }


def graph_of(names: Sequence[str], config) -> CommunicationGraph:
    """The graph a scenario's ``graph`` section (``preset``, ``edges``, ``weights``,
    ``leader_edges``) describes over ``names`` (cart order): the one place it is built, for
    the scenario's own checks and for the controllers (``mjbench.control.from_scenario``)."""
    if config.preset == "chain":
        return chain(names)
    if config.preset == "ring":
        return ring(names)
    weights = config.weights or (1.0,) * len(config.edges)
    edges = [(j, i, w) for (j, i), w in zip(config.edges, weights)]
    return CommunicationGraph.from_edges(names, edges, config.leader_edges)


def chain(names: Sequence[str]) -> CommunicationGraph:
    """leader -> names[0] -> names[1] -> ... (project default; F A nilpotent, rho(F A) = 0)."""
    names = tuple(names)
    edges = tuple((names[p], names[p + 1]) for p in range(len(names) - 1))
    return CommunicationGraph.from_edges(names, edges, {names[0]} if names else set())


def ring(names: Sequence[str]) -> CommunicationGraph:
    """leader -> names[0] -> names[1] -> ... -> names[-1] -> names[0].

    For N agents rho(F A) = 0.5 ** (1 / N) (the cycle gain is 1/2, from F_00 = 1/2),
    e.g. 0.794 for N = 3. Needs N >= 2.
    """
    names = tuple(names)
    if len(names) < 2:
        raise ValueError(f"a ring needs at least 2 agents, got {names}")
    edges = tuple((names[p], names[(p + 1) % len(names)]) for p in range(len(names)))
    return CommunicationGraph.from_edges(names, edges, {names[0]})


def star(names: Sequence[str]) -> CommunicationGraph:
    """leader -> names[0] (the hub) -> every other agent.

    A tree, so F A is nilpotent (rho(F A) = 0), and every agent is at most two hops from
    the leader whatever N is. Needs N >= 1.
    """
    names = tuple(names)
    if not names:
        raise ValueError("a star needs at least 1 agent")
    edges = tuple((names[0], leaf) for leaf in names[1:])
    return CommunicationGraph.from_edges(names, edges, {names[0]})


def random_spanning_tree(
    names: Sequence[str], seed: int = 0, *, extra_edges: int = 0, leader_links: int = 1
) -> CommunicationGraph:
    """A random directed graph that contains a spanning tree rooted at the leader.

    The tree: the agents are visited in a random order; the first ``leader_links`` hear the
    leader, every later one hears one agent visited before it, drawn uniformly (a random
    recursive tree, so Assumption 4 holds by construction). Then ``extra_edges`` further
    edges j -> i (no self loops or repeats; they may close cycles) are added at random.
    With every agent reachable from the leader, F A is substochastic with rho(F A) < 1.
    Deterministic in ``seed``.
    """
    names = tuple(names)
    if not names:
        raise ValueError("a random spanning tree needs at least 1 agent")
    if not 1 <= leader_links <= len(names):
        raise ValueError(f"leader_links must be in 1..{len(names)}, got {leader_links}")
    rng = np.random.default_rng(int(seed))
    order = [names[k] for k in rng.permutation(len(names))]
    leaders = set(order[:leader_links])
    edges: list[tuple[str, str]] = []
    for position in range(leader_links, len(order)):
        parent = order[int(rng.integers(0, position))]
        edges.append((parent, order[position]))
    present = set(edges)
    candidates = [(j, i) for j in names for i in names if j != i and (j, i) not in present]
    if extra_edges > len(candidates):
        raise ValueError(f"only {len(candidates)} more edges are possible, asked for {extra_edges}")
    for k in rng.choice(len(candidates), size=int(extra_edges), replace=False) if extra_edges else ():
        edges.append(candidates[int(k)])
    return CommunicationGraph.from_edges(names, edges, leaders)
