"""Evaluate scenario signals c(t), w(t): values, derivatives, jumps, breakpoints, exosystem form.

A signal is a sum of the terms of :mod:`mjbench.network.schema`. Between consecutive
*breakpoints* (steps, window edges, ramp starts, piecewise knots) every term is

    a0 + a1 (t - t_a) + sum_omega [alpha_omega sin(omega t) + beta_omega cos(omega t)],

the output of a linear exosystem; :meth:`Signal.segment_form` returns that form, which the
exact integrator of :mod:`mjbench.network.dynamics` appends to the closed loop. The
derivative (away from jumps), its bound sup |s'| and the jumps feed Corollary 1's bound.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from mjbench.network import schema as S


@dataclass
class SegmentForm:
    """a0 + a1 (t - t_a) + sum over omega of alpha sin(omega t) + beta cos(omega t) on one segment."""

    a0: float = 0.0
    a1: float = 0.0
    trig: dict[float, list[float]] = field(default_factory=dict)  # omega -> [alpha, beta]

    def add(self, other: "SegmentForm") -> None:
        self.a0 += other.a0
        self.a1 += other.a1
        for omega, (a, b) in other.trig.items():
            slot = self.trig.setdefault(omega, [0.0, 0.0])
            slot[0] += a
            slot[1] += b


def _window(term, t: np.ndarray) -> np.ndarray:
    on = np.ones_like(t, dtype=bool)
    if term.start_s is not None:
        on &= t >= term.start_s
    if term.end_s is not None:
        on &= t < term.end_s
    return on


def _raw_value(term, t: np.ndarray) -> np.ndarray:
    if isinstance(term, S.ConstantTerm):
        return np.full_like(t, term.value, dtype=float)
    if isinstance(term, S.StepTerm):
        return np.where(t >= term.time_s, term.value, 0.0)
    if isinstance(term, S.SineTerm):
        return term.amplitude * np.sin(term.frequency_rad_s * t + term.phase_rad)
    if isinstance(term, S.RampTerm):
        return np.where(t >= term.time_s, term.slope * (t - term.time_s), 0.0)
    if isinstance(term, S.PiecewiseConstantTerm):
        times = np.array([p[0] for p in term.points])
        values = np.array([p[1] for p in term.points])
        k = np.searchsorted(times, t, side="right") - 1
        return np.where(k >= 0, values[np.clip(k, 0, None)], 0.0)
    if isinstance(term, S.PiecewiseLinearTerm):
        times = np.array([p[0] for p in term.points])
        values = np.array([p[1] for p in term.points])
        return np.interp(t, times, values)
    raise TypeError(term)


def _raw_derivative(term, t: np.ndarray) -> np.ndarray:
    if isinstance(term, (S.ConstantTerm, S.StepTerm, S.PiecewiseConstantTerm)):
        return np.zeros_like(t, dtype=float)
    if isinstance(term, S.SineTerm):
        return term.amplitude * term.frequency_rad_s * np.cos(term.frequency_rad_s * t + term.phase_rad)
    if isinstance(term, S.RampTerm):
        return np.where(t >= term.time_s, term.slope, 0.0)
    if isinstance(term, S.PiecewiseLinearTerm):
        times = np.array([p[0] for p in term.points])
        values = np.array([p[1] for p in term.points])
        slopes = np.concatenate([[0.0], np.diff(values) / np.diff(times) if len(times) > 1 else [], [0.0]])
        k = np.searchsorted(times, t, side="right")
        return slopes[k]
    raise TypeError(term)


def _derivative_bound(term) -> float:
    if isinstance(term, S.SineTerm):
        return abs(term.amplitude) * term.frequency_rad_s
    if isinstance(term, S.RampTerm):
        return abs(term.slope)
    if isinstance(term, S.PiecewiseLinearTerm) and len(term.points) > 1:
        p = np.array(term.points)
        return float(np.max(np.abs(np.diff(p[:, 1]) / np.diff(p[:, 0]))))
    return 0.0


def _own_breakpoints(term) -> list[float]:
    points: list[float] = []
    if isinstance(term, (S.StepTerm, S.RampTerm)):
        points.append(term.time_s)
    elif isinstance(term, (S.PiecewiseConstantTerm, S.PiecewiseLinearTerm)):
        points.extend(p[0] for p in term.points)
    if term.start_s is not None:
        points.append(term.start_s)
    if term.end_s is not None:
        points.append(term.end_s)
    return points


def _raw_segment_form(term, t_a: float, t_mid: float) -> SegmentForm:
    """The term's form on the segment starting at t_a that contains t_mid (no window)."""
    if isinstance(term, S.ConstantTerm):
        return SegmentForm(a0=term.value)
    if isinstance(term, S.StepTerm):
        return SegmentForm(a0=term.value if t_mid >= term.time_s else 0.0)
    if isinstance(term, S.SineTerm):
        omega = term.frequency_rad_s
        if omega == 0.0:
            return SegmentForm(a0=term.amplitude * math.sin(term.phase_rad))
        return SegmentForm(trig={omega: [term.amplitude * math.cos(term.phase_rad), term.amplitude * math.sin(term.phase_rad)]})
    if isinstance(term, S.RampTerm):
        if t_mid < term.time_s:
            return SegmentForm()
        return SegmentForm(a0=term.slope * (t_a - term.time_s), a1=term.slope)
    if isinstance(term, S.PiecewiseConstantTerm):
        return SegmentForm(a0=float(_raw_value(term, np.array([t_mid]))[0]))
    if isinstance(term, S.PiecewiseLinearTerm):
        value = float(_raw_value(term, np.array([t_a]))[0]) if t_a >= term.points[0][0] else term.points[0][1]
        slope = float(_raw_derivative(term, np.array([t_mid]))[0])
        return SegmentForm(a0=value, a1=slope)
    raise TypeError(term)


class Signal:
    """A scalar signal s(t) = sum of scenario terms. Times in s; values vectorised over ``t``."""

    def __init__(self, terms: Sequence):
        self.terms = tuple(terms)

    def __call__(self, t) -> np.ndarray | float:
        t_arr = np.asarray(t, dtype=float)
        total = np.zeros_like(t_arr, dtype=float)
        for term in self.terms:
            total = total + np.where(_window(term, t_arr), _raw_value(term, t_arr), 0.0)
        return float(total) if np.ndim(t) == 0 else total

    def derivative(self, t) -> np.ndarray | float:
        """s'(t) away from jumps (right derivative at kinks)."""
        t_arr = np.asarray(t, dtype=float)
        total = np.zeros_like(t_arr, dtype=float)
        for term in self.terms:
            total = total + np.where(_window(term, t_arr), _raw_derivative(term, t_arr), 0.0)
        return float(total) if np.ndim(t) == 0 else total

    def derivative_bound(self) -> float:
        """An upper bound of sup_t |s'(t)| away from jumps (sum of the terms' bounds)."""
        return float(sum(_derivative_bound(term) for term in self.terms))

    def breakpoints(self, t_end: float) -> list[float]:
        """Sorted times in (0, t_end) where the signal may jump or kink."""
        points = {p for term in self.terms for p in _own_breakpoints(term)}
        return sorted(p for p in points if 0.0 < p < t_end)

    def jumps(self, t_end: float) -> list[tuple[float, float]]:
        """``(t_k, s(t_k) - s(t_k^-))`` for every jump in (0, t_end)."""
        out = []
        for p in self.breakpoints(t_end):
            value = float(self(p))
            delta = value - self.left_limit(p)
            if abs(delta) > 1e-14 * (1.0 + abs(value)):
                out.append((p, delta))
        return out

    def left_limit(self, t: float) -> float:
        """s(t^-): the value just before ``t`` (every term is continuous from the left between knots)."""
        total = 0.0
        for term in self.terms:
            if term.start_s is not None and t <= term.start_s:
                continue
            if term.end_s is not None and t > term.end_s:
                continue
            total += _left_raw(term, t)
        return total

    def segment_form(self, t_a: float, t_b: float) -> SegmentForm:
        """The exosystem form valid on [t_a, t_b), which must contain no breakpoint inside."""
        t_mid = 0.5 * (t_a + t_b)
        form = SegmentForm()
        for term in self.terms:
            if term.start_s is not None and t_mid < term.start_s:
                continue
            if term.end_s is not None and t_mid >= term.end_s:
                continue
            form.add(_raw_segment_form(term, t_a, t_mid))
        return form

    def integral(self, t: np.ndarray) -> np.ndarray:
        """int_0^t s(tau) d tau at each (ascending, >= 0) time of ``t``, exactly, segment by segment."""
        t = np.asarray(t, dtype=float)
        t_end = float(t.max()) if t.size else 0.0
        edges = [0.0, *self.breakpoints(t_end), t_end]
        out = np.zeros_like(t)
        done = 0.0  # integral up to the current segment's start
        for t_a, t_b in zip(edges, edges[1:]):
            if t_b <= t_a:
                continue
            f = self.segment_form(t_a, t_b)
            inside = (t > t_a) & (t <= t_b)
            for tt, mask in ((t[inside], inside), (np.array([t_b]), None)):
                tau = tt - t_a
                val = f.a0 * tau + 0.5 * f.a1 * tau**2
                for omega, (alpha, beta) in f.trig.items():
                    val = val + alpha * (np.cos(omega * t_a) - np.cos(omega * tt)) / omega
                    val = val + beta * (np.sin(omega * tt) - np.sin(omega * t_a)) / omega
                if mask is not None:
                    out[mask] = done + val
                else:
                    done += float(val[0])
        return out

    def sine_terms(self) -> list[S.SineTerm]:
        return [term for term in self.terms if isinstance(term, S.SineTerm)]


def _left_raw(term, t: float) -> float:
    """The raw term's left limit at t."""
    if isinstance(term, S.StepTerm):
        return term.value if t > term.time_s else 0.0
    if isinstance(term, S.PiecewiseConstantTerm):
        times = [p[0] for p in term.points]
        k = bisect.bisect_left(times, t) - 1
        return term.points[k][1] if k >= 0 else 0.0
    return float(_raw_value(term, np.array([t]))[0])  # continuous raw terms


def constant_signal(value: float) -> Signal:
    return Signal([S.ConstantTerm(type="constant", value=float(value))])
