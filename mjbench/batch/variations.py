"""Scenario variations for Monte Carlo runs: overrides by key path, seeds, random draws.

Every variation is expressed as a complete :class:`~mjbench.scenario.schema.Scenario`, so a
batched run and a single run (``run_scenario``) of the same scenario are the same
experiment (tests/test_batch_montecarlo.py checks that they give the same result).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence

import numpy as np

from mjbench.scenario import seeding
from mjbench.scenario.loader import apply_overrides, override_text, validate_document
from mjbench.scenario.schema import Scenario

SEED_ANGLE_HALF_WIDTH_RAD = 0.01
"""The default jitter of :func:`with_seed`: each pendulum's start angle moves by U(-0.01, 0.01) rad."""


def with_overrides(scenario: Scenario, overrides: Iterable[str] | Mapping[str, object], *, source: str = "variation") -> Scenario:
    """The scenario with ``key.path=value`` overrides applied (as ``--set``), revalidated.

    ``overrides`` is a list of ``"key.path=value"`` strings or a mapping ``{key.path: value}``
    (values written by :func:`~mjbench.scenario.loader.override_text`, parsed back exactly). Carts can be named: ``platform.carts.agent1.mass_kg``.
    """
    if isinstance(overrides, Mapping):
        overrides = [f"{key}={override_text(value)}" for key, value in overrides.items()]
    document = apply_overrides(scenario.model_dump(mode="json"), list(overrides), source=source)
    return validate_document(document, source=source)


def with_seed(scenario: Scenario, seed: int, jitter_rad: float = SEED_ANGLE_HALF_WIDTH_RAD) -> Scenario:
    """The scenario with ``seed`` set and every pendulum's start angle moved by the seed rule
    (:func:`mjbench.scenario.seeding.with_seed`, the rule of suites and the environments): a
    draw of U(-jitter_rad, +jitter_rad) rad from ``numpy.random.default_rng(seed)`` added to
    the angle, one draw per cart in cart order, bare carts included. Revalidated.

    Changed with issue 22: this used to *replace* each pendulum's angle by U(-0.01, 0.01), drawn
    for pendulum carts only, so runs seeded here now start at other angles than before (the
    scenario's angle plus the draw, and the draws of a scenario with bare carts are others).
    """
    seeded = seeding.with_seed(scenario, seed, jitter_rad)
    return validate_document(seeded.model_dump(mode="json"), source=f"seed {seed}")


def random_variations(
    scenario: Scenario,
    n: int,
    *,
    seed: int = 0,
    relative_spread: Mapping[str, float] | None = None,
    seeds: bool = True,
) -> list[Scenario]:
    """``n`` scenarios with parameters drawn around the scenario's values.

    Args:
        relative_spread: ``{key.path: r}``: each run draws the value x (1 + U(-r, r)); the default
            varies Coulomb and static friction by 30 % (kept static >= Coulomb), the cable
            stiffness by 50 %, every cart's mass by 10 %.
        seeds: also give run k the seed ``seed + k`` (initial pendulum angles, :func:`with_seed`).
    """
    base = scenario.model_dump(mode="json")
    if relative_spread is None:
        relative_spread = {"uncertainty.friction.coulomb_n": 0.3, "uncertainty.cable.stiffness_n_per_m": 0.5}
        relative_spread.update({f"platform.carts.{c.name}.mass_kg": 0.1 for c in scenario.platform.carts})
    rng = np.random.default_rng(int(seed))
    runs = []
    for k in range(int(n)):
        values = {}
        for path, spread in relative_spread.items():
            values[path] = _get(base, path, scenario) * (1.0 + float(rng.uniform(-spread, spread)))
        if "uncertainty.friction.coulomb_n" in values and "uncertainty.friction.static_n" not in values:
            ratio = scenario.uncertainty.friction.static_n / max(scenario.uncertainty.friction.coulomb_n, 1e-300)
            values["uncertainty.friction.static_n"] = values["uncertainty.friction.coulomb_n"] * max(ratio, 1.0)
        run = with_overrides(scenario, values, source=f"variation {k}")
        if seeds:
            run = with_seed(run, seed + k)
        runs.append(run.model_copy(update={"name": f"{scenario.name}-{k:04d}"[:64]}))
    return runs


def grid(scenario: Scenario, axes: Mapping[str, Sequence[object]]) -> list[Scenario]:
    """Every combination of the values of ``axes`` (``{key.path: [v1, v2, ...]}``), in C order."""
    keys = list(axes)
    runs = []
    for index in np.ndindex(*[len(axes[k]) for k in keys]):
        values = {k: axes[k][i] for k, i in zip(keys, index)}
        runs.append(with_overrides(scenario, values, source="grid"))
    return runs


def _get(document: dict, path: str, scenario: Scenario) -> float:
    node = document
    for key in path.split("."):
        if isinstance(node, list):
            names = [item.get("name") for item in node if isinstance(item, dict)]
            node = node[names.index(key)] if key in names else node[int(key)]
        else:
            node = node[key]
    return float(node)
