"""Driver placement (beyond the thesis): where to put k PI driver agents.

Objective: the largest steady-state deviation max_i |x*_i - c| (Corollary 3's quantity), for

* ``any_one``: the worst case over which single agent m of a set M misbehaves, with |w| given:
  value(S) = |w| max_{m in M} max_i |phi_i^(m)|, phi^(m) = x*^(m) - 1 c;
* ``simultaneous``: every m in M misbehaving at once with disturbance w each.

One driver (k = 1) goes through Theorem 1 (3.16): x* = 1 c + J^-1 (d - b) w for every candidate
b (on a tree this is Theorem 2: value = |w| max_m d_G(v_d, v_m), so "as close as possible").
Several drivers use the extension x*_F = c + L_FF^-1 (D w)_F, x*_S = c (equal to
:func:`mjbench.network.theory.theorem1` with B of rank k; tested). The steady state does not depend
on gamma1, gamma2, so neither does the placement.

Methods: ``exact`` scores every k-subset of the candidates; ``greedy`` adds the best driver one at
a time and then runs a 1-swap local search; the report gives both values and their gap (and the
gap to the exact optimum whenever that was computed).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from mjbench.errors import MjbenchInputError
from mjbench.network.graphs import Graph
from mjbench.network import theory


@dataclass(frozen=True)
class Score:
    """One driver set (indices), its largest deviation, where it occurs and for which misbehaver."""

    drivers: tuple[int, ...]
    value: float
    argmax: tuple[int, ...]
    worst_misbehaving: tuple[int, ...]


class Objective:
    """Scores driver sets on a graph for a misbehaving set (indices) and a disturbance |w|."""

    def __init__(self, graph: Graph, misbehaving: Sequence[int], mode: str = "any_one", disturbance: float = 1.0,
                 gamma1: float = 1.0, gamma2: float = 1.0):
        if mode not in ("any_one", "simultaneous"):
            raise ValueError(mode)
        self.graph, self.mode, self.w = graph, mode, float(disturbance)
        self.misbehaving = tuple(int(m) for m in misbehaving)
        self.gamma1, self.gamma2 = gamma1, gamma2
        self.evaluations = 0
        self._pinv = None

    #: above this many nodes one driver is scored from the Laplacian pseudo-inverse (one O(n^3)
    #: factorisation, then O(n |M|) per candidate) instead of one Theorem 1 solve per candidate;
    #: identical by x* - 1 c = w phi, L phi = d - b, phi_d = 0 (tested)
    fast_threshold = 120

    def score(self, drivers: Sequence[int]) -> Score:
        self.evaluations += 1
        drivers = tuple(sorted(int(d) for d in drivers))
        if len(drivers) == 1:
            if self.graph.n > self.fast_threshold:
                return self._score_pinv(drivers)
            return self._score_theorem1(drivers)
        return self._score_grounded(drivers)

    def _score_theorem1(self, drivers: tuple[int, ...]) -> Score:
        """k = 1: Theorem 1 (3.16), x* - 1 c = J^-1 (d - b) w, one column per misbehaver (c = 0)."""
        g = self.graph
        (d,) = drivers
        jmat = g.laplacian.copy()
        jmat[d, d] += self.gamma1  # J = L + gamma1 b b^T
        rhs = np.zeros((g.n, len(self.misbehaving)))
        rhs[list(self.misbehaving), range(len(self.misbehaving))] = 1.0
        rhs[d, :] -= 1.0  # d - b
        cols = np.linalg.solve(jmat, rhs) * self.w
        if self.mode == "simultaneous":
            top, arg, _ = theory.deviation_extremes(cols.sum(axis=1), 0.0)
            return Score(drivers, top, tuple(arg), self.misbehaving)
        peaks = np.abs(cols).max(axis=0)
        best = float(peaks.max())
        worst_cols = [j for j in range(len(peaks)) if peaks[j] >= best - 1e-12 * max(1.0, best)]
        arg = set()
        for j in worst_cols:
            arg |= set(theory.deviation_extremes(cols[:, j], 0.0)[1])
        return Score(drivers, best, tuple(sorted(arg)), tuple(self.misbehaving[j] for j in worst_cols))

    def _score_pinv(self, drivers: tuple[int, ...]) -> Score:
        """k = 1 from L^+: phi^(d, m) = L^+ (e_m - e_d) shifted so that phi_d = 0."""
        if self._pinv is None:
            self._pinv = np.linalg.pinv(self.graph.laplacian, hermitian=True)
        lp = self._pinv
        (d,) = drivers
        ms = list(self.misbehaving)
        cols = lp[:, ms] - lp[:, [d]]  # L^+ (d_m - b), one column per misbehaver
        cols = (cols - cols[d][None, :]) * self.w  # ground v_d: phi_d = 0
        if self.mode == "simultaneous":
            top, arg, _ = theory.deviation_extremes(cols.sum(axis=1), 0.0)
            return Score(drivers, top, tuple(arg), self.misbehaving)
        peaks = np.abs(cols).max(axis=0)
        best = float(peaks.max())
        worst_cols = [j for j in range(len(peaks)) if peaks[j] >= best - 1e-12 * max(1.0, best)]
        arg = set()
        for j in worst_cols:
            arg |= set(theory.deviation_extremes(cols[:, j], 0.0)[1])
        return Score(drivers, best, tuple(sorted(arg)), tuple(self.misbehaving[j] for j in worst_cols))

    def _score_grounded(self, drivers: tuple[int, ...]) -> Score:
        g = self.graph
        free = np.setdiff1d(np.arange(g.n), drivers)
        if free.size == 0:
            return Score(drivers, 0.0, tuple(range(g.n)), self.misbehaving)
        lap = g.laplacian[np.ix_(free, free)]
        pos = {int(v): k for k, v in enumerate(free)}
        if self.mode == "simultaneous":
            rhs = np.zeros(free.size)
            for m in self.misbehaving:
                if m in pos:
                    rhs[pos[m]] += self.w
            phi = np.zeros(g.n)
            phi[free] = np.linalg.solve(lap, rhs)
            top, arg, _ = theory.deviation_extremes(phi, 0.0)
            return Score(drivers, top, tuple(arg), self.misbehaving)
        cols = [pos[m] for m in self.misbehaving if m in pos]
        if not cols:
            return Score(drivers, 0.0, tuple(range(g.n)), self.misbehaving)
        rhs = np.zeros((free.size, len(cols)))
        rhs[cols, range(len(cols))] = 1.0
        green = np.linalg.solve(lap, rhs) * abs(self.w)  # columns: phi^(m) on the free nodes
        peaks = green.max(axis=0)  # the maximum principle puts each peak at m itself
        best = float(peaks.max())
        tol = 1e-12 * max(1.0, best)
        worst_cols = [j for j in range(len(cols)) if peaks[j] >= best - tol]
        arg = set()
        for j in worst_cols:
            col = green[:, j]
            arg |= {int(free[i]) for i in np.flatnonzero(col >= best - 1e-9 * max(1.0, best))}
        worst = tuple(int(free[cols[j]]) for j in worst_cols)
        return Score(drivers, best, tuple(sorted(arg)), worst)


@dataclass
class PlacementResult:
    """Outcome of :func:`place`. All node references are indices."""

    k: int
    method: str
    best: Score
    ranking: list[Score]
    subsets_total: int
    exact_value: float | None = None
    greedy_value: float | None = None
    local_search_value: float | None = None
    evaluations: int = 0
    notes: list[str] = field(default_factory=list)


def place(objective: Objective, candidates: Sequence[int], k: int, method: str = "auto",
          max_subsets: int = 200_000, keep: int | None = None) -> PlacementResult:
    """Choose ``k`` drivers among ``candidates`` (indices) minimising the objective.

    ``keep``: how many entries of the ranking to keep (None = all scored sets; the greedy
    method ranks the candidates of its last step).
    """
    candidates = sorted(set(int(c) for c in candidates))
    if k > len(candidates):
        raise MjbenchInputError(f"placement: {k} drivers asked for but only {len(candidates)} candidate nodes")
    total = math.comb(len(candidates), k)
    if method == "auto":
        method = "exact" if total <= max_subsets else "greedy"
    if method == "exact":
        if total > 10 * max_subsets:
            raise MjbenchInputError(
                f"placement: exact search over {total} subsets exceeds 10 x max_subsets ({max_subsets}); use method: greedy"
            )
        scores = [objective.score(s) for s in itertools.combinations(candidates, k)]
        scores.sort(key=_key)
        return PlacementResult(k, "exact", scores[0], scores[: keep or len(scores)], total,
                               exact_value=scores[0].value, evaluations=objective.evaluations)
    if method != "greedy":
        raise ValueError(method)
    chosen: list[int] = []
    last_round: list[Score] = []
    for _ in range(k):
        last_round = sorted((objective.score(chosen + [c]) for c in candidates if c not in chosen), key=_key)
        chosen = list(last_round[0].drivers)
    greedy = last_round[0]
    improved = _local_search(objective, candidates, greedy)
    result = PlacementResult(k, "greedy", improved, last_round[: keep or len(last_round)], total,
                             greedy_value=greedy.value, local_search_value=improved.value,
                             evaluations=objective.evaluations)
    if improved.value < greedy.value:
        result.notes.append(f"1-swap local search improved the greedy set by {greedy.value - improved.value:.6g}")
    return result


def _key(score: Score):
    return (round(score.value, 12), score.drivers)


def _local_search(objective: Objective, candidates: Sequence[int], start: Score, max_rounds: int = 100) -> Score:
    """Best-improvement 1-swap descent from ``start``."""
    current = start
    for _ in range(max_rounds):
        best = current
        inside = set(current.drivers)
        for out in current.drivers:
            for inn in candidates:
                if inn in inside:
                    continue
                trial = objective.score([d for d in current.drivers if d != out] + [inn])
                if trial.value < best.value - 1e-12 * max(1.0, best.value):
                    best = trial
        if best is current:
            return current
        current = best
    return current


def greedy_vs_exact(objective: Objective, candidates: Sequence[int], k: int) -> tuple[float, float, float]:
    """(greedy value, greedy + 1-swap value, exact value) for a study of the greedy gap."""
    exact = place(objective, candidates, k, method="exact", max_subsets=10**9).best.value
    greedy = place(objective, candidates, k, method="greedy")
    return greedy.greedy_value, greedy.local_search_value, exact
