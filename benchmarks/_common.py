"""Helpers shared by the benchmark scripts: one-core setup and robust timing."""

from __future__ import annotations

import os
import statistics
import time


def pin_one_core() -> None:
    """Make numpy/BLAS/numba use one thread, so ratios are per core. Call before importing
    numpy (the scripts do)."""
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
                "NUMBA_NUM_THREADS"):
        os.environ.setdefault(var, "1")
    if hasattr(os, "sched_setaffinity"):
        try:
            os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
        except OSError:
            pass


def best_of(fn, *, repeat: int, number: int = 1, clock=time.perf_counter) -> float:
    """Median time of ``repeat`` runs of ``number`` calls, per call, in seconds.

    The median is used rather than the minimum so that one lucky run on a noisy machine
    does not flatter the result. ``clock`` is wall time by default; ``time.process_time``
    (this process's CPU time) is steadier for single-threaded work on a shared machine.
    """
    times = []
    for _ in range(repeat):
        t0 = clock()
        for _ in range(number):
            fn()
        times.append((clock() - t0) / number)
    return statistics.median(times)
