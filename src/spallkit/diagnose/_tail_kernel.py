"""The compiled walk of the comb statistic's tail table
(:func:`spallkit.diagnose.evidence._log_tail_table`), beside its numpy twin
``evidence._tail_walk_numpy`` (tested equal). Imported only where numba is loaded
already, so that the diagnosis alone stays free of numba's start-up."""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def tail_walk(step, n_steps, slow, h):
    """``log P(S > k h)`` for ``k < n_steps``: ``step`` (the matrix exponential of one grid
    step, slowest decay factored out) applied to the ones vector step after step, the
    vector kept in range by moving its scale into the log. A table is 10,001 small
    matrix-vector products: ~50 ms in Python, ~13 ms here; ``np.dot`` is the same BLAS
    product as the twin's ``@``."""
    v = np.ones(step.shape[0])
    out = np.empty(n_steps)
    log_scale = 0.0
    for k in range(n_steps):
        out[k] = math.log(max(v[0], 1e-300)) + log_scale - slow * k * h
        v = np.dot(step, v)
        if v[0] < 1e-100:  # keep the vector in range; its scale goes to the log
            log_scale += math.log(v[0])
            v = v / v[0]
    return out
