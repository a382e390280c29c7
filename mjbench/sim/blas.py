"""One BLAS thread for the simulation processes.

The controllers' set-up (scipy ``expm``, the Lyapunov solve) wakes OpenBLAS's worker
threads, which then spin for a while. On a 2-CPU machine they take a CPU from the
simulation: measured here, the runner's CPU cost per 1 ms step fell from 9.2 to 7.0 us with
one BLAS thread, and two sweep or comparison workers stop stealing each other's CPU. The
agents' matrices are 5 x 5; one BLAS thread is all they use. mjbench's own processes (the
CLI, sweep and comparison workers, the benchmark) call :func:`limit_blas_threads`; as a
library, mjbench leaves the caller's BLAS alone.
"""

from __future__ import annotations

from pathlib import Path


def limit_blas_threads(n: int = 1) -> list[str]:
    """Limit every loaded OpenBLAS to ``n`` threads; return the libraries limited (best effort).

    The controller's set-up (scipy ``expm``, the Lyapunov solve) wakes OpenBLAS's worker
    threads, which then spin for a while: on a 2-CPU machine they take a CPU from the
    simulation and doubled the measured cost of a step right after each set-up. The
    agents' matrices are 5 x 5; one BLAS thread is all they use anyway. (Same effect as
    ``OPENBLAS_NUM_THREADS=1`` before numpy is imported.)
    """
    import ctypes

    limited = []
    try:
        paths = sorted({line.split()[-1] for line in open("/proc/self/maps") if "openblas" in line.lower()})
    except OSError:
        return limited
    for path in paths:
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for name in ("scipy_openblas_set_num_threads64_", "scipy_openblas_set_num_threads",
                     "openblas_set_num_threads64_", "openblas_set_num_threads"):
            function = getattr(lib, name, None)
            if function is not None:
                function.argtypes = [ctypes.c_int]
                function.restype = None
                function(int(n))
                limited.append(f"{Path(path).name}:{name}")
                break
    return limited


def single_blas_thread_for_this_process() -> None:
    """For mjbench's command-line processes: one BLAS thread here and in every worker process
    started from here (``OPENBLAS_NUM_THREADS=1`` unless the user set it; libraries already
    loaded are limited now). A user's own ``OPENBLAS_NUM_THREADS`` is respected."""
    import os

    if "OPENBLAS_NUM_THREADS" in os.environ:
        return
    os.environ["OPENBLAS_NUM_THREADS"] = "1"
    limit_blas_threads(1)
