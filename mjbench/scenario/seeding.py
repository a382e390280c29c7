"""One rule for what a seed changes in a scenario (``mjbench suite`` seeds, the learning
environments' ``reset(seed=...)``): the scenario's ``seed`` (the random faults' streams) and,
optionally, each pendulum's start angle."""

from __future__ import annotations

import numpy as np


def with_seed(scenario, seed: int, jitter_rad: float):
    """The scenario with ``seed``; with ``jitter_rad`` > 0 each pendulum cart starts at an angle
    moved by a uniform draw in +/- jitter_rad (rad; ``numpy.random.default_rng(seed)``, one draw
    per cart in order, bare carts included so that the draws do not depend on which carts carry
    pendulums)."""
    update = {"seed": int(seed)}
    if jitter_rad > 0.0:
        rng = np.random.default_rng(int(seed))
        carts = []
        for cart in scenario.platform.carts:
            draw = float(rng.uniform(-jitter_rad, jitter_rad))
            if cart.pendulum != "none":
                cart = cart.model_copy(update={"initial_angle_rad": cart.initial_angle_rad + draw})
            carts.append(cart)
        update["platform"] = scenario.platform.model_copy(update={"carts": tuple(carts)})
    return scenario.model_copy(update=update)
