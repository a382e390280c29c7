"""Thesis Chapter 3: a network of single-integrator agents with misbehaving agents and PI driver agents.

Modules: :mod:`schema` (the ``kind: network`` scenario), :mod:`graphs`, :mod:`signals`,
:mod:`model` (A_g, B_g of (3.12)), :mod:`dynamics` (exact / adaptive simulation),
:mod:`theory` (Lemmas 1-2, Theorems 1-2, Corollaries 1 and 3, extensions), :mod:`placement`,
:mod:`studies` (the cycle conjecture, greedy gaps), :mod:`figures`, :mod:`run`, :mod:`cli`.

From Python: ``run_network(load_network_scenario(path))``, then ``write_network_run(run, out)``.
The names load on first use.
"""

from mjbench._exports import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(__name__, {
    "load_network_scenario": "mjbench.network.loader:load_network_scenario",
    "NetworkScenario": "mjbench.network.schema:NetworkScenario",
    "run_network": "mjbench.network.run:run_network",
    "NetworkRun": "mjbench.network.run:NetworkRun",
    "write_network_run": "mjbench.network.run:write_network_run",
})
