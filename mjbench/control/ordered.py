"""The controllers' small vector products, in one fixed floating-point order.

numpy hands ``A @ x`` and ``x @ y`` to OpenBLAS, whose summation order (and use of fused
multiply-adds) depends on the micro-kernel it picks for the CPU: SkylakeX on an AVX-512
Intel, Haswell or Zen elsewhere, another on ARM. The same law then gives voltages that differ
in the last bit from one machine to the next, and the compiled controller (``kernel.c``) can
match the readable one bit for bit on only one kind of CPU (it did, until a run on an AMD EPYC
showed 1e-16 V differences from the first tick).

So the per-tick products of the reference laws are computed here, in plain IEEE double
arithmetic, left to right, with no fused multiply-add: ``s = 0; s = s + a_i * b_i`` for
i = 0, 1, ..., n - 1. ``kernel.c`` does exactly the same (``dot``, ``matvec``, ``vecmat``,
compiled with ``-ffp-contract=off``), so the two controllers agree bit for bit on every CPU.
The vectors are short (an agent's 3-5 states, 13 for the centralized law's row), so Python
loops cost about a microsecond each. One-off set-up products (gains, discretizations) still
use numpy: their results are handed to both controllers alike.
"""

from __future__ import annotations

import numpy as np


def dot(a, b) -> float:
    """sum_i a_i b_i, left to right, no FMA. a, b: 1-D, same length n (any n >= 0)."""
    s = 0.0
    for x, y in zip(np.asarray(a, dtype=float).tolist(), np.asarray(b, dtype=float).tolist()):
        s = s + x * y
    return s


def matvec(A, x) -> np.ndarray:
    """A x: y_i = dot(A[i, :], x). A: (m, n), x: (n,) -> (m,)."""
    rows = np.asarray(A, dtype=float).tolist()
    xs = np.asarray(x, dtype=float).tolist()
    out = []
    for row in rows:
        s = 0.0
        for a, b in zip(row, xs):
            s = s + a * b
        out.append(s)
    return np.array(out, dtype=float)


def vecmat(x, A) -> np.ndarray:
    """x A: y_j = sum_i x_i A_ij, i left to right. x: (m,), A: (m, n) -> (n,)."""
    A = np.asarray(A, dtype=float)
    return matvec(A.T, x)


def norm(a) -> float:
    """The Euclidean (Frobenius) norm sqrt(dot(a, a)) of a flattened array, in this order."""
    flat = np.asarray(a, dtype=float).reshape(-1)
    return float(np.sqrt(dot(flat, flat)))
