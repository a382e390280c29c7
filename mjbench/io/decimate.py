"""Envelope decimation of long sampled signals for plotting (pure numpy).

A 500 s run recorded every 10 ms has 50,001 samples per signal, but a figure panel is only a
few hundred pixels wide: drawing every sample costs time and shows nothing more. An
*envelope* decimation keeps, for each pixel column of the panel, the sample with the
smallest and the one with the largest value (in their time order), so the drawn line covers
exactly the same vertical extent in every column as the full line would: chattering keeps
its band and a one-sample spike keeps its peak. It also keeps each column's first and last
sample, so the segments joining neighbouring columns are the true ones (the "M4" scheme).
Antialiased, a dense band drawn from 4 samples a column can look a little lighter than drawn
from all of them; :mod:`mjbench.io.figures` therefore uses 2 columns a pixel. On top of that
it keeps, verbatim,

* the first and the last sample,
* every sample within ``keep_columns`` columns' time of each instant in ``keep_times``
  (switch-on instants, fault window starts and ends, monitor events), so a transient at an
  event can be zoomed into and inspected sample by sample,
* the samples at both ends of every run of NaN samples, so NaN gaps (a bare cart's
  pendulum angle, a non-finite state) still break the line exactly where they did.

The result is a sorted subset of the *original* samples (values are never averaged or
interpolated), of at most ``4 * columns`` samples plus the kept event windows and NaN-run ends.
"""

from __future__ import annotations

import numpy as np

__all__ = ["envelope_indices", "envelope"]


def envelope_indices(
    t: np.ndarray,
    y: np.ndarray,
    columns: int,
    *,
    keep_times=(),
    keep_columns: float = 3.0,
    t_range: tuple[float, float] | None = None,
) -> np.ndarray:
    """Indices of the samples an envelope decimation keeps (see the module docstring).

    Args:
        t: (T,) sample times in s, non-decreasing.
        y: (T,) sample values (any unit); NaN samples are allowed.
        columns: number of pixel columns the interval ``t_range`` spans (use at least the
            axes' width in pixels); the interval is cut into ``columns`` equal bins.
        keep_times: instants (s) around which every sample is kept.
        keep_columns: half-width of each kept window around ``keep_times``, in columns
            (i.e. ``keep_columns * (t1 - t0) / columns`` seconds).
        t_range: (t0, t1) in s spanned by the ``columns``; default ``(t[0], t[-1])``;
            samples outside it count to the first or the last column.

    Returns:
        (K,) int64 indices into ``t``/``y``, strictly increasing, K <= T. A series of at
        most ``4 * columns`` samples is returned whole (``arange(T)``): four samples per
        column would not reduce it.
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.ndim != 1 or y.shape != t.shape:
        raise ValueError(f"t and y must be (T,) arrays of one length, got {t.shape} and {y.shape}")
    n = t.size
    columns = int(columns)
    if columns < 1:
        raise ValueError(f"columns must be >= 1, got {columns}")
    if n <= 4 * columns:
        return np.arange(n, dtype=np.int64)
    if np.any(np.diff(t) < 0):
        raise ValueError("t must be non-decreasing")
    t0, t1 = (float(t[0]), float(t[-1])) if t_range is None else (float(t_range[0]), float(t_range[1]))
    span = t1 - t0
    if not span > 0:
        return np.arange(n, dtype=np.int64)

    # Bin of every sample; t is sorted, so the bins are contiguous runs of samples.
    col = np.floor((t - t0) * (columns / span)).astype(np.int64)
    np.clip(col, 0, columns - 1, out=col)
    new_bin = np.empty(n, dtype=bool)
    new_bin[0] = True
    np.not_equal(col[1:], col[:-1], out=new_bin[1:])
    starts = np.flatnonzero(new_bin)
    segment = np.cumsum(new_bin) - 1  # (T,) index of each sample's (non-empty) bin

    finite = np.isfinite(y)
    keep = np.zeros(n, dtype=bool)
    # The first and last sample of every bin (so also of the whole series).
    keep[starts] = True
    keep[starts[1:] - 1] = True
    keep[n - 1] = True
    if finite.any():
        low = np.where(finite, y, np.inf)
        high = np.where(finite, y, -np.inf)
        for values, extreme in ((low, np.minimum), (high, np.maximum)):
            per_bin = extreme.reduceat(values, starts)
            hit = np.flatnonzero(finite & (values == per_bin[segment]))
            if hit.size:  # the first sample reaching the bin's extreme, in each bin with a finite one
                bins = segment[hit]
                first = np.empty(hit.size, dtype=bool)
                first[0] = True
                np.not_equal(bins[1:], bins[:-1], out=first[1:])
                keep[hit[first]] = True
    if not finite.all():
        # Both ends of every NaN run, and the finite samples around it: the gaps stay exact.
        change = np.flatnonzero(finite[1:] != finite[:-1])
        keep[change] = True
        keep[change + 1] = True
    if len(keep_times):
        width = keep_columns * span / columns
        instants = np.asarray(keep_times, dtype=float).ravel()
        lo = np.searchsorted(t, instants - width, side="left")
        hi = np.searchsorted(t, instants + width, side="right")
        for a, b in zip(lo, hi):
            keep[a:b] = True
    return np.flatnonzero(keep).astype(np.int64, copy=False)

def envelope(t: np.ndarray, y: np.ndarray, columns: int, **kw) -> tuple[np.ndarray, np.ndarray]:
    """``(t[k], y[k])`` for ``k = envelope_indices(t, y, columns, **kw)``: the decimated
    (K,) times in s and (K,) values in the unit of ``y``."""
    t = np.asarray(t)
    y = np.asarray(y)
    k = envelope_indices(t, y, columns, **kw)
    return t[k], y[k]
