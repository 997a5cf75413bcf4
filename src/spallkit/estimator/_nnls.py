"""Log-spectral distances after a non-negative fit of level, floor and background: a numba
kernel and its plain-numpy twin (tested equal), for :func:`~.compare.log_distances`.

Each fit is a non-negative least-squares problem (NNLS) of two or three columns: the
model spectrum, a white floor and optionally a background shape, all relative to the
measured spectrum. The solution of an NNLS problem is the unconstrained least-squares
solution on one subset of the columns (its support), so solving every subset and keeping
the best one whose coefficients are all non-negative is exact (the active-set
characterisation; C. L. Lawson and R. J. Hanson, *Solving Least Squares Problems*, 1974,
Ch. 23). A subset whose columns are dependent is skipped: its fit is that of a smaller
subset, which is enumerated too.

Why not ``scipy.optimize.nnls``, which solves the same problems: it takes one per call,
and an estimate poses about a hundred thousand of them, each of a few hundred rows, where
its per-call overhead was a fifth of the estimator's time.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

#: relative size of a subset's normal-equation determinant (columns scaled to unit norm)
#: below which the columns count as dependent
DEPENDENT = 1e-12

#: the floor of a fitted spectrum, as in the definition (no log of zero)
TINY = 1e-300


@njit(cache=True)
def _solve_subset(g, r, idx, k, x):
    """Least-squares coefficients on the columns ``idx[:k]`` from the normal equations
    ``g x = r`` (Cramer's rule, k <= 3). Returns False when the columns are dependent."""
    if k == 1:
        a = g[idx[0], idx[0]]
        if a <= DEPENDENT:
            return False
        x[0] = r[idx[0]] / a
        return True
    if k == 2:
        i, j = idx[0], idx[1]
        det = g[i, i] * g[j, j] - g[i, j] * g[j, i]
        if det <= DEPENDENT:
            return False
        x[0] = (r[i] * g[j, j] - g[i, j] * r[j]) / det
        x[1] = (g[i, i] * r[j] - g[j, i] * r[i]) / det
        return True
    a, b, c = g[0, 0], g[0, 1], g[0, 2]
    d, e, f = g[1, 0], g[1, 1], g[1, 2]
    p, q, s = g[2, 0], g[2, 1], g[2, 2]
    c00 = e * s - f * q
    c01 = f * p - d * s
    c02 = d * q - e * p
    det = a * c00 + b * c01 + c * c02
    if det <= DEPENDENT:
        return False
    x[0] = (r[0] * c00 + b * (f * r[2] - r[1] * s) + c * (r[1] * q - e * r[2])) / det
    x[1] = (a * (r[1] * s - f * r[2]) + r[0] * c01 + c * (d * r[2] - r[1] * p)) / det
    x[2] = (a * (e * r[2] - r[1] * q) + b * (r[1] * p - d * r[2]) + r[0] * c02) / det
    return True


@njit(cache=True)
def log_distances_kernel(measured, models, backgrounds):
    """Mean squared log difference of ``measured (n,)`` and the best non-negative fit
    ``a model + b + c background`` of each row of ``models (B, n)`` (``backgrounds (B, n)``,
    or ``(0, n)`` for none), on relative residuals. Returns ``(B,)``."""
    n = measured.size
    n_rows = models.shape[0]
    p = 3 if backgrounds.shape[0] > 0 else 2
    m = np.empty(n)
    for i in range(n):
        m[i] = max(measured[i], TINY)
    cols = np.empty((3, n))
    g = np.empty((3, 3))
    r = np.empty(3)
    norm = np.empty(3)
    idx = np.empty(3, dtype=np.int64)
    x = np.empty(3)
    fit = np.empty(n)
    best_fit = np.empty(n)
    out = np.empty(n_rows)
    for row in range(n_rows):
        for i in range(n):
            w = 1.0 / m[i]
            cols[0, i] = models[row, i] * w
            cols[1, i] = w
            if p == 3:
                cols[2, i] = backgrounds[row, i] * w
        for j in range(p):
            s = 0.0
            for i in range(n):
                s += cols[j, i] * cols[j, i]
            norm[j] = math.sqrt(s) if s > 0.0 else 1.0
            for i in range(n):
                cols[j, i] /= norm[j]
        for j in range(p):
            s = 0.0
            for i in range(n):
                s += cols[j, i]
            r[j] = s
            for k in range(j, p):
                s = 0.0
                for i in range(n):
                    s += cols[j, i] * cols[k, i]
                g[j, k] = s
                g[k, j] = s
        best = math.inf
        found = False
        for subset in range(1, 1 << p):
            k = 0
            for j in range(p):
                if subset >> j & 1:
                    idx[k] = j
                    k += 1
            if not _solve_subset(g, r, idx, k, x):
                continue
            feasible = True
            for j in range(k):
                if x[j] < 0.0:
                    feasible = False
            if not feasible:
                continue
            res = 0.0
            for i in range(n):
                f = 0.0
                for j in range(k):
                    f += x[j] * cols[idx[j], i]
                fit[i] = f
                res += (1.0 - f) * (1.0 - f)
            if res < best:
                best = res
                found = True
                best_fit[:] = fit
        total = 0.0
        for i in range(n):
            f = best_fit[i] * m[i] if found else 0.0
            d = math.log(m[i] / max(f, TINY))
            total += d * d
        out[row] = total / n
    return out


def log_distances_numpy(measured, models, backgrounds) -> np.ndarray:
    """Plain-numpy twin of :func:`log_distances_kernel`, all rows at once."""
    m = np.maximum(np.asarray(measured, dtype=float), TINY)
    w = 1.0 / m
    cols = [models * w, np.broadcast_to(w, models.shape)]
    if backgrounds.shape[0] > 0:
        cols.append(backgrounds * w)
    d = np.stack(cols, axis=1)  # (B, p, n)
    norm = np.sqrt(np.sum(d * d, axis=2, keepdims=True))
    d = d / np.where(norm > 0.0, norm, 1.0)
    g = np.einsum("bjn,bkn->bjk", d, d)
    r = d.sum(axis=2)
    n_rows, p, n = d.shape
    best = np.full(n_rows, np.inf)
    best_fit = np.zeros((n_rows, n))
    for subset in range(1, 1 << p):
        idx = [j for j in range(p) if subset >> j & 1]
        x, ok = _solve_subsets(g[:, idx][:, :, idx], r[:, idx])
        fit = np.einsum("bj,bjn->bn", x, d[:, idx])
        res = np.sum((1.0 - fit) ** 2, axis=1)
        better = ok & np.all(x >= 0.0, axis=1) & (res < best)
        best[better] = res[better]
        best_fit[better] = fit[better]
    return np.mean(np.log(m / np.maximum(best_fit * m, TINY)) ** 2, axis=1)


def _solve_subsets(g: np.ndarray, r: np.ndarray):
    """The normal equations ``g (B, k, k) x = r (B, k)`` with the kernel's dependence test:
    ``(x, ok)``, ``x`` zero where not ok."""
    det = np.linalg.det(g)
    ok = det > DEPENDENT
    x = np.zeros_like(r)
    if ok.any():
        x[ok] = np.linalg.solve(g[ok], r[ok][..., None])[..., 0]
    return x, ok
