"""The one seed rule: what a seed changes in a scenario.

``with_seed(scenario, seed, jitter_rad)`` sets the scenario's ``seed`` (the streams of its random
faults) and moves each pendulum cart's start angle (``initial_angle_rad``) by a draw of
U(-jitter_rad, +jitter_rad) rad from ``numpy.random.default_rng(seed)``: one draw per cart, in
the scenario's cart order, bare carts included (they draw and discard theirs, so that the
draws do not depend on which carts carry pendulums). ``jitter_rad`` = 0 draws nothing and
leaves the angles as they are. Nothing else in a run is random.

Its users: ``mjbench suite`` seeds (``initial_angle_jitter_rad``), the PettingZoo environment's
``reset(seed=...)``, :func:`mjbench.batch.with_seed` (default jitter 0.01 rad) and the dm_control
environment (:mod:`mjbench.envs.dm_env_platform`: ``load(scenario, random=SEED)`` starts its
first episode at these angles; later episodes go on drawing from the same generator).
"""

from __future__ import annotations

import numpy as np


def start_angle_offsets(rng: np.random.Generator, n_carts: int, jitter_rad: float) -> np.ndarray:
    """The rule's draws: ``rng.uniform(-jitter_rad, jitter_rad)`` once per cart, in cart order
    (rad, shape (n_carts,)); zeros, with nothing drawn, when ``jitter_rad`` is 0."""
    if not jitter_rad > 0.0:
        return np.zeros(n_carts)
    return np.array([float(rng.uniform(-jitter_rad, jitter_rad)) for _ in range(n_carts)])


def with_seed(scenario, seed: int, jitter_rad: float):
    """The scenario with ``seed`` and each pendulum cart's start angle moved by the rule's draw
    (module docstring; ``jitter_rad`` in rad, >= 0)."""
    update = {"seed": int(seed)}
    if jitter_rad > 0.0:
        offsets = start_angle_offsets(np.random.default_rng(int(seed)), len(scenario.platform.carts), jitter_rad)
        carts = tuple(cart if cart.pendulum == "none" else
                      cart.model_copy(update={"initial_angle_rad": cart.initial_angle_rad + float(offset)})
                      for cart, offset in zip(scenario.platform.carts, offsets))
        update["platform"] = scenario.platform.model_copy(update={"carts": carts})
    return scenario.model_copy(update=update)
