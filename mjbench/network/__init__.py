"""Thesis Chapter 3: a network of single-integrator agents with misbehaving agents and PI driver agents.

Modules: :mod:`schema` (the ``kind: network`` scenario), :mod:`graphs`, :mod:`signals`,
:mod:`model` (A_g, B_g of (3.12)), :mod:`dynamics` (exact / adaptive simulation),
:mod:`theory` (Lemmas 1-2, Theorems 1-2, Corollaries 1 and 3, extensions), :mod:`placement`,
:mod:`studies` (the cycle conjecture, greedy gaps), :mod:`figures`, :mod:`run`, :mod:`cli`.
"""
