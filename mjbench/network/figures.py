"""Figures (PNG, matplotlib Agg): trajectories coloured by steady-state group, and the graph.

* :func:`plot_trajectories`: x_i(t) for every agent, one colour per group of agents sharing a
  steady-state value (as thesis Figs. 3.2-3.9, where agents with almost identical trajectories
  share a colour); dashed lines at the Theorem 1 values when the inputs are constant at the end;
  without control, the average predicted by (3.6) in black.
* :func:`plot_graph`: the graph with the driver agents (squares) and misbehaving agents
  (triangles) marked, nodes coloured like the trajectories, and P_dm drawn in orange (Fig. 3.8).
"""

from __future__ import annotations

import textwrap
from pathlib import Path
from typing import Sequence

import numpy as np

from mjbench.network.graphs import Graph


def groups_by_value(values: np.ndarray, rel_tol: float = 1e-6) -> list[list[int]]:
    """Indices grouped by equal value (within rel_tol of the spread), groups in ascending value."""
    values = np.asarray(values, dtype=float)
    order = np.argsort(values, kind="stable")
    spread = max(float(np.ptp(values)) if values.size else 0.0, 1e-12)
    out: list[list[int]] = []
    for i in order:
        if out and abs(values[i] - values[out[-1][-1]]) <= rel_tol * spread:
            out[-1].append(int(i))
        else:
            out.append([int(i)])
    return [sorted(g) for g in out]


def _colours(count: int):
    import matplotlib

    if count <= 10:
        cmap = matplotlib.colormaps["tab10"]
        return [cmap(i) for i in range(count)]
    cmap = matplotlib.colormaps["viridis"]
    return [cmap(i / max(count - 1, 1)) for i in range(count)]


def plot_trajectories(path: Path, t: np.ndarray, x: np.ndarray, graph: Graph, groups: list[list[int]],
                      group_values: Sequence[float] | None, drivers: Sequence[int], misbehaving: Sequence[int],
                      title: str, average: np.ndarray | None = None) -> Path:
    """Write the trajectory figure. ``x`` (N, n); ``groups`` index lists; ``group_values`` x* per group or None."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    colours = _colours(len(groups))
    fig, ax = plt.subplots(figsize=(9, 5.2), dpi=110)
    for k, members in enumerate(groups):
        names = ", ".join(_tag(graph.labels[i], i, drivers, misbehaving) for i in members)
        if len(names) > 60:
            names = names[:57] + "..."
        label = f"x* = {group_values[k]:.6g}: {names}" if group_values is not None else names
        for j, i in enumerate(members):
            ax.plot(t, x[:, i], color=colours[k], lw=1.2, label=label if j == 0 else None)
        if group_values is not None:
            ax.axhline(group_values[k], color=colours[k], lw=0.8, ls="--")
    if average is not None:
        ax.plot(t, average, color="black", lw=1.0, ls="--", label="average, eq. (3.6)")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("x_i(t)")
    ax.set_title(textwrap.fill(title, 100), fontsize=10)
    ax.grid(alpha=0.3)
    legend_cols = 1 if len(groups) <= 8 else 2
    ax.legend(fontsize=7, loc="best", ncol=legend_cols, title="d = driver, m = misbehaving", title_fontsize=7)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, bbox_inches="tight")
    plt.close(fig)
    return path


def _tag(label: int, index: int, drivers: Sequence[int], misbehaving: Sequence[int]) -> str:
    tag = str(label)
    if index in drivers:
        tag += "(d)"
    if index in misbehaving:
        tag += "(m)"
    return tag


def plot_graph(path: Path, graph: Graph, node_group: np.ndarray, n_groups: int, drivers: Sequence[int],
               misbehaving: Sequence[int], highlight_path: Sequence[int] | None, title: str) -> Path:
    """Write the graph figure; ``node_group[i]`` is the colour group of index i."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    pos = layout(graph, root=(drivers[0] if drivers else misbehaving[0]))
    colours = _colours(max(n_groups, 1))
    size = float(np.clip(2600.0 / max(graph.n, 1), 30.0, 420.0))
    fig, ax = plt.subplots(figsize=(8, 6), dpi=110)
    on_path = set()
    if highlight_path:
        on_path = {(min(a, b), max(a, b)) for a, b in zip(highlight_path, highlight_path[1:])}
    for i, j in graph.edges:
        hot = (i, j) in on_path
        ax.plot(*pos[[i, j]].T, color="tab:orange" if hot else "0.6", lw=3.0 if hot else 1.0, zorder=1)
    for i in range(graph.n):
        marker = "s" if i in drivers else ("^" if i in misbehaving else "o")
        edge = "black" if i in drivers else ("red" if i in misbehaving else "0.3")
        ax.scatter(*pos[i], s=size * (1.6 if marker != "o" else 1.0), marker=marker, color=colours[node_group[i]],
                   edgecolors=edge, linewidths=2.0 if marker != "o" else 0.8, zorder=2)
        if graph.n <= 80:
            r, g, b = colours[node_group[i]][:3]
            ink = "white" if 0.299 * r + 0.587 * g + 0.114 * b < 0.5 else "black"
            ax.annotate(str(graph.labels[i]), pos[i], ha="center", va="center", fontsize=7 if graph.n > 30 else 9,
                        color=ink, zorder=3)
    handles = [
        Line2D([], [], marker="s", ls="", color="white", markeredgecolor="black", markeredgewidth=2, label="driver agent"),
        Line2D([], [], marker="^", ls="", color="white", markeredgecolor="red", markeredgewidth=2, label="misbehaving agent"),
    ]
    if on_path:
        handles.append(Line2D([], [], color="tab:orange", lw=3, label="path P_dm"))
    ax.legend(handles=handles, fontsize=8, loc="upper left", bbox_to_anchor=(1.0, 1.0), frameon=False)
    ax.set_title(textwrap.fill(title, 80), fontsize=10)
    ax.set_axis_off()
    ax.set_aspect("equal", adjustable="datalim")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, bbox_inches="tight")
    plt.close(fig)
    return path


def layout(graph: Graph, root: int = 0, seed: int = 0) -> np.ndarray:
    """(n, 2) coordinates: the generator's own, a layered tree drawing, or a spring layout."""
    if graph.positions is not None:
        return np.asarray(graph.positions, dtype=float)
    if graph.n == 1:
        return np.zeros((1, 2))
    if graph.is_tree:
        return _tree_layout(graph, root)
    return _spring_layout(graph, seed)


def _tree_layout(graph: Graph, root: int) -> np.ndarray:
    """Depth along x (from ``root``), leaves spread evenly along y, parents centred on children."""
    pos = np.zeros((graph.n, 2))
    children: dict[int, list[int]] = {root: []}
    order = [root]
    parent = {root: -1}
    for u in order:
        for v in graph.neighbours[u]:
            if v not in parent:
                parent[v] = u
                children.setdefault(u, []).append(v)
                children[v] = []
                order.append(v)
    depth = graph.bfs_distances(root)
    next_leaf = [0.0]

    def place(u: int) -> float:
        kids = children.get(u, [])
        if not kids:
            y = next_leaf[0]
            next_leaf[0] += 1.0
        else:
            y = float(np.mean([place(v) for v in kids]))
        pos[u] = (depth[u], -y)
        return y

    import sys

    limit = sys.getrecursionlimit()
    sys.setrecursionlimit(max(limit, 4 * graph.n + 100))
    try:
        place(root)
    finally:
        sys.setrecursionlimit(limit)
    return pos


def _spring_layout(graph: Graph, seed: int) -> np.ndarray:
    """Fruchterman-Reingold from a spectral start (deterministic)."""
    n = graph.n
    vals, vecs = np.linalg.eigh(graph.laplacian)
    pos = vecs[:, 1:3] if n > 2 else np.c_[vecs[:, -1], np.zeros(n)]
    pos = pos / max(float(np.abs(pos).max()), 1e-12)
    pos = pos + np.random.default_rng(seed).normal(scale=0.02, size=pos.shape)
    if n > 400:
        return pos
    k = 1.0 / np.sqrt(n)
    adj = graph.adjacency
    temperature = 0.1
    for _ in range(300):
        delta = pos[:, None, :] - pos[None, :, :]
        dist = np.maximum(np.linalg.norm(delta, axis=-1), 1e-3)
        force = (k * k / dist**2 - adj * dist / k)[:, :, None] * delta
        disp = force.sum(axis=1)
        length = np.maximum(np.linalg.norm(disp, axis=1, keepdims=True), 1e-9)
        pos = pos + disp / length * np.minimum(length, temperature)
        temperature *= 0.985
    return pos
