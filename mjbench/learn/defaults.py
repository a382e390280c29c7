"""The training's defaults, importable without numpy (``mjbench train --help`` must stay light).

The policy's own defaults (hidden units, u_max) are the learned law's
(:data:`mjbench.laws.learned.DEFAULT_HIDDEN`, :data:`~mjbench.laws.learned.DEFAULT_U_MAX_V`); they
are repeated here for the help text and checked equal by tests/test_learned.py.
"""

DEFAULT_GENERATIONS = 40  # CMA-ES generations (the shipped policy's budget: about 23 min on 2 cores)
DEFAULT_POPULATION = 10  # candidates per generation
DEFAULT_SIGMA0 = 0.2  # CMA-ES's initial step size on the weights
DEFAULT_HIDDEN = 8  # hidden tanh units per network
DEFAULT_U_MAX_V = 2.0  # the residual's bound u_max (V)
