"""Scenarios of N carts: the paper's platform stretched to a longer track, with a chosen graph.

``n_cart_scenario(12, graph="ring")`` gives 12 carts cycling through the paper's three kinds
(long pendulum, bare, medium pendulum) every ``spacing_m`` along a track just long enough
for them (the paper's 1.02 m for N = 3 at 0.3 m), each cart's cable anchored behind its own
start (the paper's three share the track centre), and everything else (friction, sensors,
leader, gains by pendulum kind, adaptation) from ``base`` (default ``scenarios/paper.yaml``
as shipped, i.e. the built-in defaults with the paper's values).

Graphs: ``chain`` and ``ring`` (the schema presets), ``star`` and ``random`` (a random
spanning tree rooted at the leader plus ``extra_edges``; see :mod:`mjbench.control.graph`),
written as explicit edges with ``graph.preset: none``.
"""

from __future__ import annotations

from mjbench.control.graph import random_spanning_tree, star
from mjbench.errors import MjbenchInputError
from mjbench.scenario.loader import validate_document
from mjbench.scenario.schema import Scenario

PAPER_KINDS = ("long", "none", "medium")
END_MARGIN_M = 0.21  # paper: outer carts at +/-0.30 m on a 1.02 m track
GRAPHS = ("chain", "ring", "star", "random")


def n_cart_scenario(
    n: int,
    *,
    graph: str = "chain",
    base: Scenario | None = None,
    spacing_m: float = 0.3,
    kinds: tuple[str, ...] = PAPER_KINDS,
    seed: int = 0,
    extra_edges: int = 0,
    name: str | None = None,
) -> Scenario:
    """A scenario with ``n`` carts named agent1..agentN (see the module docstring).

    Raises:
        MjbenchInputError: n < 1, an unknown graph, or a layout the schema refuses (e.g. a
            cable anchor beyond +/-5 m: use a smaller ``spacing_m`` for very long tracks).
    """
    if n < 1:
        raise MjbenchInputError(f"n_cart_scenario: n must be >= 1, got {n}")
    if graph not in GRAPHS:
        raise MjbenchInputError(f"n_cart_scenario: graph must be one of {GRAPHS}, got {graph!r}")
    if graph == "ring" and n < 2:
        raise MjbenchInputError("n_cart_scenario: a ring needs at least 2 carts")
    base = base if base is not None else Scenario()
    doc = base.model_dump(mode="json")
    names = [f"agent{k + 1}" for k in range(n)]
    positions = [round((k - (n - 1) / 2.0) * spacing_m, 12) for k in range(n)]
    doc["platform"]["carts"] = [
        {"name": nm, "position_m": x, "pendulum": kinds[k % len(kinds)]} for k, (nm, x) in enumerate(zip(names, positions))
    ]
    doc["platform"]["track_length_m"] = round((n - 1) * spacing_m + 2 * END_MARGIN_M, 12)
    cable = doc["uncertainty"]["cable"]
    doc["uncertainty"]["carts"] = {nm: {"cable": {**cable, "neutral_position_m": x}} for nm, x in zip(names, positions)}
    doc["controller"]["agents"] = {}
    doc["faults"] = []
    if graph in ("chain", "ring"):
        doc["graph"] = {"preset": graph}
    else:
        g = star(names) if graph == "star" else random_spanning_tree(names, seed, extra_edges=extra_edges)
        doc["graph"] = {
            "preset": "none",
            "edges": [[j, i] for j, i, _ in g.edges],
            "leader_edges": sorted(g.leader_connected, key=names.index),
        }
    doc["name"] = name or f"{base.name}_n{n}_{graph}"[:64]
    return validate_document(doc, source=f"n_cart_scenario({n}, graph={graph!r})")
