"""Undirected graphs for the Chapter 3 network: Laplacian, distances, paths, bridges, generators.

A :class:`Graph` holds integer node labels (the thesis numbers nodes 1..n) and an edge list;
node *indices* 0..n-1 follow the sorted labels. Everything is plain numpy (no networkx), so
the package needs nothing beyond the project's dependencies.

Thesis notation (Sec. 3.2): adjacency A(G) with a_ij = 1 for an edge, degree D(G), Laplacian
L(G) = D(G) - A(G) (symmetric, positive semidefinite, L 1 = 0), distance d_G(v_l, v_j) = length
of a shortest path, a tree = connected acyclic graph (unique path between any two vertices).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from functools import cached_property
from typing import Iterable, Sequence

import numpy as np

from mjbench.errors import MjbenchInputError


@dataclass(frozen=True)
class Graph:
    """A simple undirected graph.

    Attributes:
        labels: node labels, sorted ascending; ``labels[i]`` is the label of index ``i``.
        edges: pairs of *indices* ``(i, j)`` with ``i < j``, no duplicates, no self-loops.
        positions: optional ``(n, 2)`` drawing coordinates (generators that have a natural
            picture, e.g. a grid or a ring, fill them; figures lay the rest out themselves).
    """

    labels: tuple[int, ...]
    edges: tuple[tuple[int, int], ...]
    positions: np.ndarray | None = field(default=None, compare=False, repr=False)

    # -- construction -----------------------------------------------------------------
    @staticmethod
    def from_edges(
        edges: Iterable[Sequence[int]], nodes: Iterable[int] = (), positions: dict[int, tuple[float, float]] | None = None
    ) -> "Graph":
        """Build from label pairs; ``nodes`` adds labels that have no edge (a one-node graph).

        Raises:
            MjbenchInputError: a self-loop or a repeated edge.
        """
        pairs = [tuple(int(v) for v in e) for e in edges]
        labels = sorted(set(int(v) for v in nodes) | {v for p in pairs for v in p})
        index = {label: i for i, label in enumerate(labels)}
        seen: set[tuple[int, int]] = set()
        out = []
        for a, b in pairs:
            if a == b:
                raise MjbenchInputError(f"graph: edge [{a}, {b}] is a self-loop; the graph must be simple")
            key = (min(index[a], index[b]), max(index[a], index[b]))
            if key in seen:
                raise MjbenchInputError(f"graph: edge [{a}, {b}] is listed twice")
            seen.add(key)
            out.append(key)
        pos = None
        if positions is not None:
            pos = np.array([positions[label] for label in labels], dtype=float)
        return Graph(tuple(labels), tuple(sorted(out)), pos)

    # -- basic matrices ---------------------------------------------------------------
    @property
    def n(self) -> int:
        """Order |G| (number of nodes)."""
        return len(self.labels)

    def index(self, label: int) -> int:
        """Index of a node label; raises MjbenchInputError for an unknown label."""
        try:
            return self._index[label]
        except KeyError:
            raise MjbenchInputError(
                f"node {label!r} is not in the graph; its nodes are {_label_range(self.labels)}"
            ) from None

    @cached_property
    def _index(self) -> dict[int, int]:
        return {label: i for i, label in enumerate(self.labels)}

    @cached_property
    def adjacency(self) -> np.ndarray:
        """A(G), ``(n, n)`` symmetric 0/1 matrix."""
        a = np.zeros((self.n, self.n))
        for i, j in self.edges:
            a[i, j] = a[j, i] = 1.0
        a.setflags(write=False)
        return a

    @cached_property
    def laplacian(self) -> np.ndarray:
        """L(G) = D(G) - A(G), ``(n, n)``."""
        a = self.adjacency
        lap = np.diag(a.sum(axis=1)) - a
        lap.setflags(write=False)
        return lap

    @cached_property
    def neighbours(self) -> tuple[tuple[int, ...], ...]:
        """N(v_i) as index tuples, ascending."""
        nb: list[list[int]] = [[] for _ in range(self.n)]
        for i, j in self.edges:
            nb[i].append(j)
            nb[j].append(i)
        return tuple(tuple(sorted(x)) for x in nb)

    # -- structure --------------------------------------------------------------------
    def bfs_distances(self, source: int) -> np.ndarray:
        """d_G(source, .) for every index (``-1`` where unreachable); ``source`` is an index."""
        dist = np.full(self.n, -1, dtype=int)
        dist[source] = 0
        queue = deque([source])
        while queue:
            u = queue.popleft()
            for v in self.neighbours[u]:
                if dist[v] < 0:
                    dist[v] = dist[u] + 1
                    queue.append(v)
        return dist

    @cached_property
    def distance_matrix(self) -> np.ndarray:
        """All-pairs d_G, ``(n, n)`` int (``-1`` where unreachable)."""
        d = np.stack([self.bfs_distances(s) for s in range(self.n)]) if self.n else np.zeros((0, 0), int)
        d.setflags(write=False)
        return d

    @cached_property
    def is_connected(self) -> bool:
        return self.n > 0 and bool(np.all(self.bfs_distances(0) >= 0))

    @cached_property
    def is_tree(self) -> bool:
        """Connected and acyclic (|E| = |V| - 1)."""
        return self.is_connected and len(self.edges) == self.n - 1

    def shortest_path(self, source: int, target: int) -> list[int]:
        """One shortest path from ``source`` to ``target`` (indices), lowest-index parents first.

        On a tree this is *the* path P_dm of Sec. 3.5.
        """
        parent = [-1] * self.n
        seen = [False] * self.n
        seen[source] = True
        queue = deque([source])
        while queue:
            u = queue.popleft()
            if u == target:
                break
            for v in self.neighbours[u]:
                if not seen[v]:
                    seen[v] = True
                    parent[v] = u
                    queue.append(v)
        if not seen[target]:
            raise ValueError("no path: the graph is not connected")
        path = [target]
        while path[-1] != source:
            path.append(parent[path[-1]])
        return path[::-1]

    @cached_property
    def bridges(self) -> frozenset[tuple[int, int]]:
        """Edges (i < j) whose removal disconnects the graph (iterative Tarjan low-link)."""
        disc = [-1] * self.n
        low = [0] * self.n
        out: set[tuple[int, int]] = set()
        timer = 0
        for root in range(self.n):
            if disc[root] >= 0:
                continue
            disc[root] = low[root] = timer
            timer += 1
            stack = [(root, -1, iter(self.neighbours[root]))]
            while stack:
                u, parent, it = stack[-1]
                advanced = False
                for v in it:
                    if v == parent:
                        continue
                    if disc[v] < 0:
                        disc[v] = low[v] = timer
                        timer += 1
                        stack.append((v, u, iter(self.neighbours[v])))
                        advanced = True
                        break
                    low[u] = min(low[u], disc[v])
                if not advanced:
                    stack.pop()
                    if parent >= 0:
                        low[parent] = min(low[parent], low[u])
                        if low[u] > disc[parent]:
                            out.add((min(u, parent), max(u, parent)))
        return frozenset(out)

    def has_unique_path(self, source: int, target: int) -> bool:
        """True iff exactly one simple path joins ``source`` and ``target``.

        Equivalent test used here: every edge of a shortest path is a bridge (an edge on a
        cycle can be bypassed, giving a second simple path; a chain of bridges cannot).
        """
        path = self.shortest_path(source, target)
        return all((min(a, b), max(a, b)) in self.bridges for a, b in zip(path, path[1:]))

    def count_simple_paths(self, source: int, target: int, limit: int = 1_000_000) -> int:
        """Number of simple paths (depth-first enumeration, stops counting at ``limit``)."""
        count = 0
        on_path = [False] * self.n
        on_path[source] = True
        stack = [(source, iter(self.neighbours[source]))]
        while stack and count < limit:
            u, it = stack[-1]
            nxt = next(it, None)
            if nxt is None:
                stack.pop()
                on_path[u] = False
                continue
            if on_path[nxt]:
                continue
            if nxt == target:
                count += 1
                continue
            on_path[nxt] = True
            stack.append((nxt, iter(self.neighbours[nxt])))
        return count

    def components_without_edges(self, removed: Iterable[tuple[int, int]]) -> np.ndarray:
        """Component id of every index after deleting the given edges (ids 0, 1, ...)."""
        cut = {(min(a, b), max(a, b)) for a, b in removed}
        comp = np.full(self.n, -1, dtype=int)
        current = 0
        for s in range(self.n):
            if comp[s] >= 0:
                continue
            comp[s] = current
            queue = deque([s])
            while queue:
                u = queue.popleft()
                for v in self.neighbours[u]:
                    if comp[v] < 0 and (min(u, v), max(u, v)) not in cut:
                        comp[v] = current
                        queue.append(v)
            current += 1
        return comp

    def components_without_nodes(self, removed: Iterable[int]) -> list[list[int]]:
        """Connected components (index lists) of G minus the given nodes."""
        gone = set(removed)
        comp = [-1] * self.n
        out: list[list[int]] = []
        for s in range(self.n):
            if s in gone or comp[s] >= 0:
                continue
            comp[s] = len(out)
            members = [s]
            queue = deque([s])
            while queue:
                u = queue.popleft()
                for v in self.neighbours[u]:
                    if v not in gone and comp[v] < 0:
                        comp[v] = len(out)
                        members.append(v)
                        queue.append(v)
            out.append(sorted(members))
        return out


def _label_range(labels: Sequence[int]) -> str:
    if labels and list(labels) == list(range(labels[0], labels[0] + len(labels))):
        return f"{labels[0]}..{labels[-1]}"
    shown = ", ".join(str(x) for x in labels[:12])
    return f"[{shown}{', ...' if len(labels) > 12 else ''}]"


# -- generators (labels 1..n, as in the thesis) -------------------------------------------


def path_graph(n: int) -> Graph:
    """v_1 - v_2 - ... - v_n."""
    return Graph.from_edges([(i, i + 1) for i in range(1, n)], nodes=range(1, n + 1),
                            positions={i: (float(i - 1), 0.0) for i in range(1, n + 1)})


def star_graph(n: int) -> Graph:
    """Node 1 joined to nodes 2..n."""
    pos = {1: (0.0, 0.0)}
    for k in range(2, n + 1):
        angle = 2 * np.pi * (k - 2) / max(n - 1, 1)
        pos[k] = (float(np.cos(angle)), float(np.sin(angle)))
    return Graph.from_edges([(1, k) for k in range(2, n + 1)], nodes=range(1, n + 1), positions=pos)


def ring_graph(n: int) -> Graph:
    """The cycle 1 - 2 - ... - n - 1 (n >= 3)."""
    pos = {k: (float(np.cos(2 * np.pi * (k - 1) / n)), float(np.sin(2 * np.pi * (k - 1) / n))) for k in range(1, n + 1)}
    return Graph.from_edges([(k, k % n + 1) for k in range(1, n + 1)], positions=pos)


def grid_graph(rows: int, cols: int) -> Graph:
    """rows x cols lattice, node (r, c) labelled r * cols + c + 1 (row-major, from 1)."""
    label = lambda r, c: r * cols + c + 1  # noqa: E731
    edges = [(label(r, c), label(r, c + 1)) for r in range(rows) for c in range(cols - 1)]
    edges += [(label(r, c), label(r + 1, c)) for r in range(rows - 1) for c in range(cols)]
    pos = {label(r, c): (float(c), float(-r)) for r in range(rows) for c in range(cols)}
    return Graph.from_edges(edges, nodes=range(1, rows * cols + 1), positions=pos)


def random_tree(n: int, rng: np.random.Generator) -> Graph:
    """A uniformly random labelled tree on 1..n (decoding a random Pruefer sequence)."""
    if n <= 2:
        return path_graph(n)
    seq = [int(v) for v in rng.integers(1, n + 1, size=n - 2)]
    return Graph.from_edges(prufer_edges(seq, n), nodes=range(1, n + 1))


def prufer_edges(seq: Sequence[int], n: int) -> list[tuple[int, int]]:
    """Edges of the labelled tree on 1..n with Pruefer sequence ``seq`` (length n - 2)."""
    import heapq

    degree = [1] * (n + 1)
    for v in seq:
        degree[v] += 1
    leaves = [v for v in range(1, n + 1) if degree[v] == 1]
    heapq.heapify(leaves)
    edges = []
    for v in seq:
        leaf = heapq.heappop(leaves)
        edges.append((leaf, v))
        degree[v] -= 1
        if degree[v] == 1:
            heapq.heappush(leaves, v)
    edges.append((heapq.heappop(leaves), heapq.heappop(leaves)))
    return edges


def random_connected(n: int, extra_edges: int, rng: np.random.Generator) -> Graph:
    """A random tree on 1..n plus ``extra_edges`` further distinct edges chosen uniformly.

    Always connected; ``extra_edges`` is capped at n(n-1)/2 - (n-1).
    """
    tree = random_tree(n, rng)
    present = {(tree.labels[i], tree.labels[j]) for i, j in tree.edges}
    missing = [(a, b) for a in range(1, n + 1) for b in range(a + 1, n + 1) if (a, b) not in present]
    k = min(extra_edges, len(missing))
    chosen = rng.choice(len(missing), size=k, replace=False) if k else []
    edges = sorted(present) + [missing[int(c)] for c in chosen]
    return Graph.from_edges(edges, nodes=range(1, n + 1))
